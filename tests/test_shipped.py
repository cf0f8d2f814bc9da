"""The shipped models on disk (prgflow.shipped) and the ONNX graphs shipped beside their weights."""

from __future__ import annotations

import json
import os
import shutil

import numpy as np
import pytest

from prgflow import shipped
from prgflow.data import frozen_set
from prgflow.errors import CheckpointError
from prgflow.estimators import create_estimator
from prgflow.io_utils import sha256_file

WITH_GRAPH = [m["name"] for m in shipped.list_shipped() if m["graph"]]


def test_the_default_network_and_the_small_default_ship_their_graph():
    assert {"resnet4-t2s2-large", "vanilla4-t2s2-small-half"} <= set(WITH_GRAPH)


@pytest.mark.parametrize("name", WITH_GRAPH)
def test_a_shipped_graph_is_the_export_of_the_weights_beside_it(name):
    d = shipped.shipped_dir(name)
    path, info = shipped.shipped_graph(name)
    assert path == os.path.join(d, "model.onnx")
    assert info["weights_sha256"] == sha256_file(os.path.join(d, "model.safetensors"))
    assert info["graph_sha256"] == sha256_file(path)
    assert info["parity_max_abs"] < 1e-3
    # its frozen-set medians were measured on the pairs of eval.json: the PyTorch column is eval.json's (up to the float
    # rounding of another batch size: at most 0.002 px on a working network's medians, 0.015 px on the 51 px gamma1-DA
    # median of the gamma2 VanillaNet as trained, whose zoom collapses there: 1e-3 of the median)
    with open(os.path.join(d, "eval.json"), encoding="utf-8") as f:
        evals = {r["set"]: r for r in json.load(f) if r["source"] == "embedded:test"}
    for row in info["accuracy"]:
        assert row["n"] == evals[row["set"]]["n"]
        assert row["torch_e_scale"] == pytest.approx(evals[row["set"]]["e_scale"], abs=0.01, rel=1e-3)
        assert row["torch_e_trans"] == pytest.approx(evals[row["set"]]["e_trans"], abs=0.01, rel=1e-3)
        assert abs(row["delta_e_scale"]) <= 0.05 and abs(row["delta_e_trans"]) <= 0.05


@pytest.mark.parametrize("name", WITH_GRAPH)
def test_the_shipped_graph_gives_the_pytorch_network_s_estimates(name):
    fs = frozen_set("gamma1-clean", n=24)
    graph, torch_net = create_estimator(f"{name}@ort-fp32"), create_estimator(name)
    assert graph.card.kind == "runtime" and graph.network is None  # the graph itself, no export
    assert graph.card.requires == ("onnxruntime",)
    h_graph, h_torch = graph.estimate(fs.p1, fs.p2), torch_net.estimate(fs.p1, fs.p2)
    np.testing.assert_allclose(h_graph, h_torch, atol=1e-3)  # 1e-3 crop units = 0.15 px
    # and it knows the pair's truth as well as the network does
    assert np.abs(h_graph - fs.labels).mean() == pytest.approx(np.abs(h_torch - fs.labels).mean(), abs=0.01)


def test_a_graph_exported_from_other_weights_is_refused_with_the_command(tmp_path, monkeypatch):
    name = "vanilla4-t2s2-small-half"
    original = shipped.shipped_dir(name)
    shutil.copytree(original, tmp_path / name)
    with open(tmp_path / name / "model.safetensors", "ab") as f:
        f.write(b"\0")  # other weights than the graph's
    monkeypatch.setattr(shipped, "PRETRAINED_DIR", str(tmp_path))
    with pytest.raises(CheckpointError, match=r"other weights.*prgflow export vanilla4-t2s2-small-half --format onnx --ship"):
        shipped.shipped_graph(name)
    shutil.copy(os.path.join(original, "model.safetensors"), tmp_path / name)
    with open(tmp_path / name / "model.onnx", "r+b") as f:
        f.truncate(1000)  # a damaged graph
    with pytest.raises(CheckpointError, match=r"model\.onnx is damaged or was changed.*re-export it"):
        shipped.shipped_graph(name)
    os.unlink(tmp_path / name / "graph.json")  # a graph without its provenance is not used either
    with pytest.raises(CheckpointError, match="provenance not found"):
        shipped.shipped_graph(name)


def test_a_model_without_a_graph_has_none_and_is_exported_when_asked(tmp_path, monkeypatch):
    name = "vanilla4-t2s2-small-half"
    shutil.copytree(shipped.shipped_dir(name), tmp_path / name)
    for f in ("model.onnx", "graph.json"):
        os.unlink(tmp_path / name / f)
    monkeypatch.setattr(shipped, "PRETRAINED_DIR", str(tmp_path))
    assert shipped.shipped_graph(name) is None
    assert [m["graph"] for m in shipped.list_shipped()] == [False]


def test_list_shipped_reads_each_model_s_config():
    rows = {m["name"]: m for m in shipped.list_shipped()}
    big = rows["resnet4-t2s2-large"]
    assert (big["arch"], big["size"], big["warps"], big["resolution"], big["grey"]) == ("resnet", "large", "Tx2,Sx2", 128, True)
    assert rows["vanilla4-t2s2-small-half"]["resolution"] == 64
    assert {r["set"] for r in big["eval"]} >= {"gamma1-clean", "gamma1-da", "gamma2-clean", "gamma2-da"}
