"""PRGFlow: SWAP-aware deep visual-inertial odometry for small drones.

The package reads like the paper: ``geometry`` (warps), ``data`` (pairs),
``models`` (IC-STN stacks of small CNN blocks), ``training``, ``evaluation``,
``baselines`` (classical estimators), ``deploy`` (ONNX/int8/TFLite, speed),
``swap`` (hardware trade-offs), ``odometry`` and ``simulation``.
"""

from prgflow.errors import PRGFlowError

__version__ = "0.1.0"
__all__ = ["Estimator", "PRGFlowError", "__version__"]


def __getattr__(name: str):
    # lazy, so that `import prgflow.geometry` does not pull in torch models
    if name == "Estimator":
        from prgflow.estimator import Estimator

        return Estimator
    raise AttributeError(name)
