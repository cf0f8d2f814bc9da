"""PRGFlow: SWAP-aware deep visual-inertial odometry for small drones.

The package reads like the paper: ``geometry`` (warps), ``data`` (pairs),
``models`` (IC-STN stacks of small CNN blocks), ``training``, ``evaluation``,
``baselines`` (classical estimators), ``deploy`` (ONNX/int8/TFLite, speed),
``swap`` (hardware trade-offs), ``odometry`` and ``simulation``.
"""

from prgflow.errors import PRGFlowError

__version__ = "0.1.0"
__all__ = ["PRGFlowError", "__version__"]
