"""Ship a model's ONNX graph beside its weights, so that it runs without PyTorch (``NAME@ort-fp32``).

:func:`ship_graph` exports the shipped model's lean fp32 graph
(:mod:`prgflow.deploy.lean_graph`, dynamic batch, checked against PyTorch at
export) into ``prgflow/pretrained/NAME/model.onnx`` and writes its provenance,
``graph.json`` (:mod:`prgflow.shipped`): the sha256 of the weights it came
from, exporter, opset, parity, package versions, and the graph's medians on
the frozen sets beside the PyTorch network's (the same pairs), so a reader can
see that the graph changes no number.  Both files are written atomically.
"""

from __future__ import annotations

import os

from prgflow.errors import DeployError
from prgflow.io_utils import atomic_path, sha256_file, write_json_atomic
from prgflow.shipped import GRAPH_FILE, GRAPH_INFO_FILE, GRAPH_RUNTIME, WEIGHTS_FILE, is_shipped, ship_command, shipped_dir

ACCURACY_LIMIT_PX = 0.05  # the graph may move no frozen-set median by more than this (paper px)


def ship_graph(name: str, n: int = 1000, progress: bool = True) -> dict:
    """Export shipped model ``name``'s graph into its folder; returns the provenance written to graph.json.

    ``n`` pairs per frozen set for the accuracy comparison (0: skip it).  Refuses
    (DeployError) when the graph moves a median by more than ``ACCURACY_LIMIT_PX``;
    the files already shipped then stay as they were.
    """
    import onnx
    import onnxruntime
    import torch

    from prgflow.deploy.onnx_export import ExportConfig, export_onnx
    from prgflow.estimators import create_estimator
    from prgflow.estimators.network import loaded_model
    from prgflow.estimators.runtime import shipped_graph_estimator

    if not is_shipped(name):
        raise DeployError(f"{name!r} is not a shipped model (prgflow models --pretrained lists them)")
    folder = shipped_dir(name)
    net = create_estimator(name, device="cpu", presmooth=False)  # the graph is the network: compare them bare
    model = loaded_model(net)
    cfg = ExportConfig(dynamic_batch=True)
    path = os.path.join(folder, GRAPH_FILE)
    info_path = os.path.join(folder, GRAPH_INFO_FILE)
    with atomic_path(path) as tmp:
        report = export_onnx(model.module, tmp, model.in_channels, cfg)
        info = {
            "weights_sha256": sha256_file(os.path.join(folder, WEIGHTS_FILE)),
            "graph_sha256": sha256_file(tmp),
            "runtime": GRAPH_RUNTIME, "graph": "lean" if cfg.lean else "deploy", "warp": cfg.warp,
            "exporter": cfg.exporter, "opset": report.opset, "dynamic_batch": True,
            "parity_max_abs": report.parity_max_abs, "nodes": sum(report.op_types.values()),
            "torch": torch.__version__, "onnx": onnx.__version__, "onnxruntime": onnxruntime.__version__,
            "command": ship_command(name).split(" (")[0],
        }
        if n:
            info["accuracy"] = _accuracy(net, tmp, name, n, progress)
            worst = max(max(abs(r["delta_e_scale"]), abs(r["delta_e_trans"])) for r in info["accuracy"])
            if worst > ACCURACY_LIMIT_PX:
                raise DeployError(f"the exported graph moves a frozen-set median of {name} by {worst:.3f} px "
                                  f"(> {ACCURACY_LIMIT_PX}); not shipped")
        write_json_atomic(info_path, info)  # before the graph's rename: a graph without it would be refused
    return info


def _accuracy(net, graph_path: str, name: str, n: int, progress: bool) -> list[dict]:
    """Per frozen set: the graph's and the PyTorch network's medians on the same ``n`` pairs, and the change."""
    from prgflow.deploy.runner import RuntimeConfig, ort_runner
    from prgflow.estimators.runtime import runner_estimator
    from prgflow.evaluation.evaluate import evaluate

    graph = runner_estimator(f"{name}@{GRAPH_RUNTIME}", ort_runner(GRAPH_RUNTIME, graph_path, RuntimeConfig(), ""),
                             grey=net.card.grey)
    rows = []
    for ref, got in zip(evaluate(net, n=n, progress=progress), evaluate(graph, n=n, progress=progress)):
        rows.append({"set": ref.set, "n": ref.n, "torch_e_scale": ref.e_scale, "torch_e_trans": ref.e_trans,
                     "graph_e_scale": got.e_scale, "graph_e_trans": got.e_trans,
                     "delta_e_scale": got.e_scale - ref.e_scale, "delta_e_trans": got.e_trans - ref.e_trans})
    return rows
