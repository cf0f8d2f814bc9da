"""``prgflow.deploy.export_job``: the library behind ``prgflow export`` (files, parity, steps, int8, JSON object)."""

import numpy as np
import pytest
import torch

from prgflow.deploy.edgetpu import EdgeTPUReport
from prgflow.deploy.export_job import ExportOptions, export_model, fp32_path
from prgflow.deploy.onnx_export import ExportConfig, example_input
from prgflow.estimators.deploy_model import load_model

TINY = "vanilla:small:PSx1"  # a random one-block network: the fastest to build and export


@pytest.fixture(scope="module")
def tiny():
    return load_model(TINY)


def test_onnx_export_writes_the_graph_and_reports_its_parity(tiny, tmp_path):
    out = str(tmp_path / "m.onnx")
    steps = []
    result = export_model(tiny, ExportOptions(out=out), on_step=lambda step, r: steps.append(step))
    assert steps == ["float32"] and result.files == [out] and result.out == out
    assert (tmp_path / "m.onnx").stat().st_size > 10_000
    assert result.opset == 17 and result.dynamic_batch is True
    assert result.parity_max_abs < 1e-4 < ExportConfig.parity_atol
    assert list(result.to_dict()) == ["model", "pretrained", "format", "out", "files", "opset", "dynamic_batch",
                                      "parity_max_abs"]
    assert result.to_dict()["pretrained"] is False and result.model == tiny.name


def test_the_written_graph_computes_what_the_network_does(tiny, tmp_path):
    from prgflow.deploy.runner import RuntimeConfig, ort_runner

    out = str(tmp_path / "s.onnx")
    export_model(tiny, ExportOptions(out=out, static_batch=2))
    x = example_input(tiny.in_channels, batch=2, seed=3)
    with torch.no_grad():
        want = tiny.module(x)[-1].numpy()
    got = ort_runner("check", out, RuntimeConfig(), "")(x.numpy())
    np.testing.assert_allclose(got, want, atol=1e-4)


def test_onnx_int8_quantises_beside_the_float_graph_and_hands_both_to_the_accuracy_function(tiny, tmp_path):
    calls = []

    def accuracy(fp32, int8, in_channels, pairs):
        calls.append((fp32.name, int8.name, in_channels, pairs))
        x = example_input(in_channels, batch=2).numpy()
        return [{"set": "probe", "max_abs_change": float(np.abs(int8(x) - fp32(x)).max())}]

    out = str(tmp_path / "m.int8.onnx")
    steps = []
    options = ExportOptions(format="onnx-int8", out=out, calibration_pairs=4, accuracy_pairs=3, edgetpu=True)
    result = export_model(tiny, options, accuracy=accuracy, on_step=lambda step, r: steps.append(step))
    assert steps == ["float32", "int8", "accuracy", "edgetpu"]
    assert result.files == [str(tmp_path / "m.fp32.onnx"), out] and all((tmp_path / f).exists() for f in result.files)
    assert calls == [("fp32", "int8", tiny.in_channels, 3)]
    assert result.accuracy_runtime == "onnxruntime" and result.accuracy_change[0]["max_abs_change"] < 0.05
    assert "4 gamma1 pairs" in result.quantization
    assert isinstance(result.edgetpu, EdgeTPUReport) and result.edgetpu.source == "onnx-mapped"
    doc = result.to_dict()
    assert list(doc)[-4:] == ["quantization", "accuracy_runtime", "accuracy_change", "edgetpu"]
    assert doc["edgetpu"]["notes"] == list(result.edgetpu.notes)


def test_no_accuracy_function_or_no_pairs_skips_the_accuracy_change(tiny, tmp_path):
    options = ExportOptions(format="onnx-int8", out=str(tmp_path / "q.int8.onnx"), calibration_pairs=2, accuracy_pairs=5)
    result = export_model(tiny, options)
    assert result.accuracy_change is None and "accuracy_change" not in result.to_dict()


@pytest.mark.parametrize("out, fmt, want", [
    ("m.onnx", "onnx", "m.onnx"),
    ("m.int8.onnx", "onnx-int8", "m.fp32.onnx"),
    ("m.onnx", "onnx-int8", "m.fp32.onnx"),
    ("d/x.int8.tflite", "tflite-int8", "d/x.fp32.tflite"),
    ("x.tflite", "tflite", "x.tflite"),
])
def test_the_float_graph_sits_beside_the_int8_one(out, fmt, want):
    assert fp32_path(out, fmt) == want


def test_the_default_file_is_named_after_the_model():
    assert ExportOptions(format="onnx-int8").paths("net") == ("net.int8.onnx", "net.fp32.onnx")
    assert ExportOptions(format="tflite", out="a/b.tflite").paths("net") == ("a/b.tflite", "a/b.tflite")
