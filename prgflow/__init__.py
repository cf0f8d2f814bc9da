"""PRGFlow: SWAP-aware deep visual-inertial odometry for small drones.

The package reads like the paper: ``geometry`` (warps), ``data`` (pairs),
``models`` (IC-STN stacks of small CNN blocks), ``training``, ``evaluation``,
``baselines`` (classical estimators), ``deploy`` (ONNX/int8/TFLite, speed),
``swap`` (hardware trade-offs), ``odometry`` and ``simulation``.
"""

from prgflow.errors import PRGFlowError

__version__ = "0.1.0"
__all__ = ["Estimator", "PRGFlowError", "__version__", "create_estimator", "list_estimators"]


def __getattr__(name: str):
    # lazy, so that `import prgflow.geometry` does not pull in torch models
    if name == "Estimator":  # the PyTorch network API: the torch extra
        from prgflow.optional import require

        require("torch", "prgflow.Estimator (the PyTorch network API; without PyTorch, "
                "create_estimator('resnet4-t2s2-large@ort-fp32') runs the shipped graph)")
        from prgflow.estimator import Estimator

        return Estimator
    if name in ("create_estimator", "list_estimators"):  # every estimator by name; the default needs no torch
        from prgflow.estimators import registry

        return getattr(registry, name)
    raise AttributeError(f"module 'prgflow' has no attribute {name!r}")
