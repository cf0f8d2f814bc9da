"""OpenVINO as an inference runtime (optional extra ``prgflow[openvino]``).

OpenVINO reads the same ONNX graphs that ``prgflow export`` writes (the
separable-warp fp32 graph, or the QDQ int8 one) and compiles them for the CPU
with its own fused kernels.  At batch 1 on one thread it is the fastest runtime
we measured for the small networks (docs/deployment.md).  Each batch size gets
its own compiled, statically shaped model (compiled on first use, then reused),
since a static shape is what OpenVINO optimises best.

Settings (documented OpenVINO CPU properties): ``INFERENCE_NUM_THREADS`` =
threads, ``NUM_STREAMS`` = 1, ``PERFORMANCE_HINT`` = ``LATENCY``,
``INFERENCE_PRECISION_HINT`` = ``f32`` by default (no silent bf16/fp16 on CPUs
that have them, so the numbers are the fp32 model's), or ``bf16`` for the
``openvino-bf16`` runtime: the fp32 graph run with bfloat16 weights and
activations, on AMX tiles where the CPU has them (Intel Sapphire Rapids and
later; see ``prgflow bench speed``'s machine line).  Its accuracy change is
measured like int8's (``prgflow bench accuracy MODEL --runtimes ort-fp32,openvino-bf16``).
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from prgflow import optional
from prgflow.errors import DeployError


def available() -> bool:
    """Whether the ``openvino`` package (extra ``prgflow[openvino]``) is installed."""
    return optional.available("openvino")


PRECISIONS = ("f32", "bf16")


def cpu_properties(threads: int, precision: str = "f32") -> dict:
    """The compile properties of every OpenVINO model here (see the module docstring)."""
    if precision not in PRECISIONS:
        raise DeployError(f"OpenVINO inference precision must be one of {PRECISIONS}, not {precision!r}")
    return {"INFERENCE_NUM_THREADS": int(threads), "NUM_STREAMS": 1, "PERFORMANCE_HINT": "LATENCY",
            "INFERENCE_PRECISION_HINT": precision}


MAX_BATCH = 64  # larger inputs run in chunks of this many pairs (one compiled model, bounded memory)


def openvino_runner_fn(onnx_path: str, threads: int, precision: str = "f32") -> tuple[Callable[[np.ndarray], np.ndarray], str]:
    """``(fn, notes)``: ``fn(x [B, 2C, 128, 128] float32) -> [B, 3] float64`` through OpenVINO on the CPU."""
    if not available():
        raise DeployError(optional.missing_message("openvino", "the OpenVINO runtime"))
    ov = optional.require("openvino", "the OpenVINO runtime", DeployError)

    from prgflow.deploy.runner import in_static_batches

    core = ov.Core()
    props = cpu_properties(threads, precision)
    requests: dict[tuple[int, ...], object] = {}

    def request(shape: tuple[int, ...]):
        if shape not in requests:
            model = core.read_model(onnx_path)
            model.reshape(list(shape))
            requests[shape] = core.compile_model(model, "CPU", props).create_infer_request()
        return requests[shape]

    def run_one(x: np.ndarray) -> np.ndarray:
        req = request(tuple(x.shape))
        req.infer({0: x})
        return np.array(req.get_output_tensor(0).data, dtype=np.float64)

    chunked = in_static_batches(run_one, MAX_BATCH)

    def run(x: np.ndarray) -> np.ndarray:
        return run_one(x) if len(x) <= MAX_BATCH else chunked(x)

    return run, f"openvino {ov.__version__.split('-')[0]}, CPU plugin, {precision} inference, static shape per batch"
