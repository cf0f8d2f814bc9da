"""Optional third-party packages: one place that imports them and names the pip extra that brings each.

The base install carries what ``prgflow fly`` needs (numpy, scipy, OpenCV,
ONNX Runtime, safetensors, PyYAML, tqdm): the default estimator runs the
shipped network from its ONNX graph (:mod:`prgflow.shipped`).  Everything else
is an extra declared in ``pyproject.toml``, PyTorch included (training, the
PyTorch networks, export); a feature that needs one calls :func:`require`, and
a command that meets a missing one stops with one line that says which extra
to install, e.g. ``pip install "prgflow[torch]"``.
"""

from __future__ import annotations

import importlib
import importlib.util
from types import ModuleType

from prgflow.errors import ConfigError, PRGFlowError

# top-level module -> the extra of pyproject.toml that installs it
EXTRAS: dict[str, str] = {
    "torch": "torch",
    "onnx": "onnx",
    "onnxruntime": "onnx",
    "onnxscript": "onnx",
    "openvino": "openvino",
    "litert_torch": "tflite",
    "ai_edge_litert": "tflite",
    "ai_edge_quantizer": "tflite",
    "tensorboard": "tensorboard",
    "rosbags": "ros",
    "pymavlink": "mavlink",
    "matplotlib": "plots",
}


def extra_of(module: str) -> str:
    """The pip extra that installs ``module`` (a dotted name is looked up by its top-level package)."""
    top = module.split(".")[0]
    if top not in EXTRAS:
        raise ConfigError(f"{module!r} is not an optional dependency of prgflow; known: {', '.join(sorted(EXTRAS))}")
    return EXTRAS[top]


def install_hint(extra: str) -> str:
    """The command that installs ``extra`` (from PyPI, or from a clone)."""
    return f'pip install "prgflow[{extra}]" (in a clone: pip install -e ".[{extra}]")'


def missing_message(module: str, purpose: str) -> str:
    """One line: what needs ``module``, that it is missing, and the command that installs it."""
    top = module.split(".")[0]
    return f"{purpose} needs the optional package {top!r}, which is not installed; {install_hint(extra_of(module))}"


def available(module: str) -> bool:
    """Whether ``module`` can be imported (checked without importing it)."""
    extra_of(module)  # only declared optional packages are asked about
    return importlib.util.find_spec(module.split(".")[0]) is not None


def require(module: str, purpose: str, error: type[PRGFlowError] = ConfigError) -> ModuleType:
    """Import and return ``module``; if its package is not installed, raise ``error`` naming the extra.

    ``purpose`` says what needs it ("ONNX export", "reading ROS bags"); the
    error class is the caller's layer (e.g. :class:`~prgflow.errors.DeployError`).
    A package that is installed but fails to import is not hidden: its own
    error propagates.
    """
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as err:
        missing = (err.name or "").split(".")[0]
        if missing != module.split(".")[0]:
            raise  # the package is there but one of *its* dependencies is not: show the real error
        raise error(missing_message(module, purpose)) from None


def pyplot(purpose: str):
    """``matplotlib.pyplot`` on the non-interactive Agg backend (files only), or the error naming ``[plots]``."""
    matplotlib = require("matplotlib", purpose)
    matplotlib.use("Agg")
    return require("matplotlib.pyplot", purpose)
