"""The bottom of deploy: what a runtime returns (:class:`Runner`), its options, and ONNX Runtime sessions.

A :class:`Runner` is a callable ``runner(x) -> h``.  Convention: ``x`` is float32
``[B, 2C, 128, 128]`` in [0, 1] (P1's channels, then P2's), ``h`` is float64
``[B, 3]`` = ``[s, tx, ty]``, crop-normalised (prgflow.data.pairs).  Static-shape
runners (TFLite) accept any ``B`` and loop over their fixed batch.

NumPy only (ONNX Runtime is imported when a session is made): the runtimes of
:mod:`prgflow.deploy.runtimes`, the TFLite and OpenVINO wrappers and the shipped
graphs (:mod:`prgflow.estimators.shipped`) all build on it, and it imports none
of them.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from prgflow.errors import DeployError, InputError
from prgflow.optional import require


@dataclass
class RuntimeConfig:
    threads: int = 1
    workdir: str = ""  # where exported graphs go; empty = a fresh temporary folder
    calibration: str = "embedded:train+procedural"  # image source for int8 calibration (training distribution)
    calibration_pairs: int = 256
    static_batch: int = 1  # batch the static-shape formats (TFLite) are built for
    ort_options: dict[str, str] = field(default_factory=dict)  # extra session config entries


@dataclass
class Runner:
    name: str
    fn: Callable[[np.ndarray], np.ndarray]
    artifact: str = ""  # the exported file, if any
    notes: str = ""

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return self.fn(check_batch(x))


def check_batch(x: np.ndarray) -> np.ndarray:
    if not isinstance(x, np.ndarray) or x.ndim != 4 or x.shape[2:] != (128, 128):
        raise InputError(f"runtime input must be a float32 array [B, 2C, 128, 128], got {getattr(x, 'shape', type(x))}")
    return np.ascontiguousarray(x, dtype=np.float32)


def network_input(p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
    """Patches ``[N, 128, 128, C]`` uint8 twice -> ``[N, 2C, 128, 128]`` float32 in [0, 1]."""
    if p1.shape != p2.shape or p1.ndim != 4:
        raise InputError(f"need two [N, 128, 128, C] patch arrays of one shape, got {p1.shape} and {p2.shape}")
    x = np.concatenate([p1, p2], axis=-1).transpose(0, 3, 1, 2)
    return np.ascontiguousarray(x, dtype=np.float32) / 255.0


def workdir(cfg: RuntimeConfig) -> str:
    if not cfg.workdir:
        cfg.workdir = tempfile.mkdtemp(prefix="prgflow-deploy-")
    os.makedirs(cfg.workdir, exist_ok=True)
    return cfg.workdir


def ort_session(path: str, cfg: RuntimeConfig):
    ort = require("onnxruntime", "the ONNX Runtime runtimes", DeployError)

    so = ort.SessionOptions()
    so.intra_op_num_threads = cfg.threads
    so.inter_op_num_threads = 1
    so.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    for k, v in cfg.ort_options.items():
        so.add_session_config_entry(k, v)
    return ort.InferenceSession(path, so, providers=["CPUExecutionProvider"])


def in_static_batches(fn: Callable[[np.ndarray], np.ndarray], batch: int) -> Callable[[np.ndarray], np.ndarray]:
    """Run ``fn`` (fixed batch ``batch``) over any number of pairs, zero-padding the last chunk."""

    def run(x: np.ndarray) -> np.ndarray:
        outs = []
        for i in range(0, len(x), batch):
            chunk = x[i:i + batch]
            n = len(chunk)
            if n < batch:
                chunk = np.concatenate([chunk, np.zeros((batch - n, *chunk.shape[1:]), chunk.dtype)])
            outs.append(np.asarray(fn(chunk))[:n])
        return np.concatenate(outs).astype(np.float64)

    return run


def ort_runner(name: str, path: str, cfg: RuntimeConfig, notes: str) -> Runner:
    sess = ort_session(path, cfg)
    graph_input = sess.get_inputs()[0]
    # looked up once: at batch 1 the small graphs take 0.15-0.35 ms, and every attribute read of the bindings counts
    feed, outputs = graph_input.name, [sess.get_outputs()[0].name]

    def run(x: np.ndarray) -> np.ndarray:
        return sess.run(outputs, {feed: x})[0].astype(np.float64)

    static = graph_input.shape[0] if isinstance(graph_input.shape[0], int) else 0
    return Runner(name, in_static_batches(run, static) if static else run, path, notes)
