"""Where a runtime spends its time: per-operator kernel time of one exported graph.

Both profilers are the runtimes' own documented ones:

- ONNX Runtime: ``SessionOptions.enable_profiling`` writes a Chrome-trace JSON;
  the events of category ``Node`` named ``*_kernel_time`` are the kernels.
- OpenVINO: the ``PERF_COUNT`` property; ``InferRequest.profiling_info`` gives
  each executed node's ``real_time`` and its kernel (``exec_type``).

Profiling adds overhead per node (most visibly in ONNX Runtime), so the
*shares* are what to read, not the absolute microseconds.  Rows are grouped by
operator type (ORT) or by node type and kernel (OpenVINO), largest first.
"""

from __future__ import annotations

import collections
import json
import os
import tempfile
from dataclasses import dataclass

import numpy as np

from prgflow.errors import DeployError
from prgflow.optional import require
from prgflow.table import Col, markdown_lines, percent


@dataclass(frozen=True)
class OpTime:
    op: str  # operator type (ORT) or "node type / kernel" (OpenVINO)
    us_per_run: float
    nodes: int  # nodes of this type executed per run

    def as_dict(self) -> dict:
        return {"op": self.op, "us_per_run": self.us_per_run, "nodes": self.nodes}


def _input(onnx_path: str, batch: int) -> tuple[str, np.ndarray]:
    onnx = require("onnx", "per-operator profiling", DeployError)

    g = onnx.load(onnx_path, load_external_data=False).graph
    inp = g.input[0]
    dims = [d.dim_value for d in inp.type.tensor_type.shape.dim]
    if len(dims) != 4:
        raise DeployError(f"{onnx_path}: expected a [B, 2C, 128, 128] input, got {dims}")
    shape = [batch if (i == 0 and not dims[0]) else (dims[i] or batch) for i in range(4)]
    return inp.name, np.random.default_rng(0).random(shape, dtype=np.float32)


def profile_onnxruntime(onnx_path: str, threads: int = 1, runs: int = 300, warmup: int = 50, batch: int = 1) -> list[OpTime]:
    ort = require("onnxruntime", "profiling ONNX Runtime", DeployError)

    name, x = _input(onnx_path, batch)
    so = ort.SessionOptions()
    so.intra_op_num_threads = threads
    so.inter_op_num_threads = 1
    so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    sess = ort.InferenceSession(onnx_path, so, providers=["CPUExecutionProvider"])
    for _ in range(warmup):
        sess.run(None, {name: x})
    so.enable_profiling = True
    with tempfile.TemporaryDirectory(prefix="prgflow-profile-") as tmp:
        so.profile_file_prefix = os.path.join(tmp, "ort")
        sess = ort.InferenceSession(onnx_path, so, providers=["CPUExecutionProvider"])
        for _ in range(warmup + runs):
            sess.run(None, {name: x})
        with open(sess.end_profiling(), encoding="utf-8") as f:
            events = json.load(f)
    total: dict[str, float] = collections.defaultdict(float)
    calls: collections.Counter = collections.Counter()
    for e in events:
        if e.get("cat") == "Node" and str(e.get("name", "")).endswith("_kernel_time"):
            op = e.get("args", {}).get("op_name", "?")
            total[op] += float(e["dur"])
            calls[op] += 1
    n = warmup + runs  # every run of the profiled session is in the trace
    return sorted((OpTime(op, t / n, calls[op] // n) for op, t in total.items()), key=lambda r: -r.us_per_run)


def profile_openvino(onnx_path: str, threads: int = 1, runs: int = 300, warmup: int = 50, batch: int = 1) -> list[OpTime]:
    from prgflow.deploy.openvino_runtime import cpu_properties

    ov = require("openvino", "profiling OpenVINO", DeployError)

    _, x = _input(onnx_path, batch)
    core = ov.Core()
    model = core.read_model(onnx_path)
    model.reshape(list(x.shape))
    req = core.compile_model(model, "CPU", cpu_properties(threads) | {"PERF_COUNT": True}).create_infer_request()
    total: dict[str, float] = collections.defaultdict(float)
    count: collections.Counter = collections.Counter()
    for i in range(warmup + runs):
        req.infer({0: x})
        if i < warmup:
            continue
        for info in req.profiling_info:
            key = f"{info.node_type} / {info.exec_type}"
            total[key] += info.real_time.total_seconds() * 1e6
            if i == warmup:
                count[key] += 1
    rows = [OpTime(k, t / runs, count[k]) for k, t in total.items() if t > 0]
    return sorted(rows, key=lambda r: -r.us_per_run)


PROFILERS = {"onnxruntime": profile_onnxruntime, "openvino": profile_openvino}


def profile_markdown(rows: list[OpTime], title: str) -> str:
    total = sum(r.us_per_run for r in rows) or 1.0
    lines = [f"### {title}", "", f"Kernel time per run: {total:.0f} us (profiling overhead included; read the shares).", "",
             *markdown_lines(rows, (Col("op", "operator"), Col("us_per_run", "us per run", ".1f"),
                                    Col(lambda r: r.us_per_run / total, "share", percent()), Col("nodes", "nodes")))]
    return "\n".join(lines) + "\n"
