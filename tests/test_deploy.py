"""Deployment: separable warp vs grid_sample, export parity, int8, runtimes, Edge TPU check, benchmark."""

import time

import numpy as np
import pytest
import torch

from prgflow.deploy.edgetpu import report_from_onnx
from prgflow.deploy.graph import DeployNet, separable_warp
from prgflow.deploy.loading import FinalPrediction, LoadedModel
from prgflow.deploy.onnx_export import ExportConfig, export_onnx, op_types
from prgflow.deploy.quantize import PairCalibrationReader, QuantConfig, calibration_batches, quantize_model
from prgflow.deploy.runtimes import RUNTIMES
from prgflow.deploy.runner import RuntimeConfig, network_input, ort_runner
from prgflow.deploy.speed import SpeedConfig, add_orb_ratios, peak_fraction, rows_to_markdown, run_speed, time_call
from prgflow.deploy.sweeps import vanilla_ps1
from prgflow.errors import DeployError, InputError, RegistryError
from prgflow.geometry.image_warp import warp_image
from prgflow.models import create_model
from prgflow.models.budget import Widths

torch.set_num_threads(1)


def tiny(arch="vanilla", warps="Tx2,Sx2", ic=True, seed=0):
    """A small PRGFlow stack whose block heads are re-drawn so that the warps between blocks are not identities."""
    torch.manual_seed(seed)
    net = create_model(arch, "small", warps, widths=Widths(4, 8), inverse_compositional=ic).eval()
    with torch.no_grad():
        for blk in net.blocks:
            for p in blk.parameters():
                if p.ndim == 2 and p.shape[0] <= 3:  # the last FC of each block
                    p.normal_(0, 0.3)
    return net


def test_separable_warp_equals_grid_sample():
    g = torch.Generator().manual_seed(1)
    img = torch.rand(5, 2, 128, 128, generator=g)
    a = 1 + 0.3 * (torch.rand(5, generator=g) - 0.5)
    tx, ty = torch.rand(5, generator=g) - 0.5, torch.rand(5, generator=g) - 0.5
    H = torch.zeros(5, 3, 3)
    H[:, 0, 0] = H[:, 1, 1] = a
    H[:, 0, 2], H[:, 1, 2], H[:, 2, 2] = tx, ty, 1
    ref, _ = warp_image(img, H)
    assert torch.allclose(separable_warp(img, a, tx, ty), ref, atol=1e-5)


def test_separable_warp_moves_content_by_whole_pixels():
    img = torch.rand(1, 1, 128, 128)
    out = separable_warp(img, torch.ones(1), torch.tensor([3 * 2 / 128]), torch.zeros(1))  # 3 px right
    assert torch.allclose(out[..., 3:], img[..., :-3], atol=1e-5) and out[..., :3].abs().max() < 1e-6


@pytest.mark.parametrize("warps,ic", [("Tx2,Sx2", True), ("PSx4", True), ("Sx1,Tx1", True), ("Tx2,Sx2", False)])
def test_deploy_graph_reproduces_the_network(warps, ic):
    net = tiny(warps=warps, ic=ic)
    x = torch.rand(3, 2, 128, 128)
    with torch.no_grad():
        ref = net(x)[-1]
        got = DeployNet(net)(x)
    assert ref.abs().max() > 0.01  # the warps are not identities
    assert torch.allclose(got, ref, atol=1e-5)


def test_the_graph_s_patch_mean_is_the_mean_in_reductions_of_one_row(monkeypatch):
    """Known truth: a mean of row means of equal rows is the mean; TFLite's int8 MEAN keeps 128 values, not 16,384."""
    net = DeployNet(tiny(warps="Tx2,Sx2", ic=True))
    parts = torch.rand(3, 2, 128 * 128) * torch.linspace(0.2, 1.0, 128 * 128)  # no two rows alike
    got = net._patch_mean(parts)
    assert got.shape == (3, 2, 1)
    assert torch.allclose(got, parts.mean(dim=2, keepdim=True), atol=1e-6)
    seen = []
    original = torch.Tensor.mean

    def spy(self, *args, **kwargs):
        seen.append(self.shape[kwargs.get("dim", args[0] if args else -1)])
        return original(self, *args, **kwargs)

    monkeypatch.setattr(torch.Tensor, "mean", spy)
    net._patch_mean(parts)
    monkeypatch.undo()
    assert seen == [128, 128]  # each reduction over one row of the patch, then over its rows


def test_int8_calibrates_on_the_warp_range_the_model_was_trained_on():
    from prgflow.estimators.deploy_model import load_model

    assert load_model("vanilla4-t2s2-small-half-gamma2").gamma == "gamma2"
    assert load_model("vanilla4-t2s2-small-half").gamma == "gamma1"
    assert load_model("vanilla:small:Tx2,Sx2").gamma == "gamma1"  # random weights: the default range
    g1, g2 = (calibration_batches(1, QuantConfig(gamma=g, n_pairs=8, batch=8))[0] for g in ("gamma1", "gamma2"))
    assert g1.shape == g2.shape == (8, 2, 128, 128) and not np.allclose(g1, g2)
    assert "gamma2 pairs" in QuantConfig(gamma="gamma2").describe()
    with pytest.raises(InputError, match="gamma"):
        calibration_batches(1, QuantConfig(gamma="gamma3", n_pairs=1))


@pytest.mark.parametrize("resolution", [128, 64])
def test_dynamic_batch_graph_has_no_shape_arithmetic(tmp_path, resolution):
    # ONNX Runtime runs shape nodes one by one at every call of a dynamic-batch graph: the
    # deployment graph has none, and still reproduces the network at any batch
    torch.manual_seed(0)
    net = create_model("vanilla", "small", "Sx1,Tx1", widths=Widths(4, 8), resolution=resolution).eval()
    rep = export_onnx(net, str(tmp_path / "d.onnx"), 1, ExportConfig(dynamic_batch=True))
    assert not {"Shape", "ConstantOfShape", "ReduceProd", "Cast"} & set(rep.op_types), rep.op_types
    assert rep.parity_max_abs < 1e-4


def test_export_dynamic_and_static_with_parity(tmp_path):
    net = tiny()
    rep = export_onnx(net, str(tmp_path / "d.onnx"), 1, ExportConfig(dynamic_batch=True))
    assert rep.parity_max_abs < 1e-4 and "MatMul" in rep.op_types and "GridSample" not in rep.op_types
    rep = export_onnx(net, str(tmp_path / "g.onnx"), 1, ExportConfig(dynamic_batch=False, batch=2, warp="gridsample"))
    assert "GridSample" in rep.op_types and rep.parity_max_abs < 1e-4
    # the static graph refuses another batch size through ONNX Runtime, the runner re-chunks
    x = np.random.default_rng(0).random((5, 2, 128, 128), dtype=np.float32)
    with torch.no_grad():
        ref = net(torch.from_numpy(x))[-1].numpy()
    assert np.abs(ort_runner("g", str(tmp_path / "g.onnx"), RuntimeConfig(), "")(x) - ref).max() < 1e-4
    with pytest.raises(InputError, match="GridSample"):
        export_onnx(net, str(tmp_path / "old.onnx"), 1, ExportConfig(opset=13))


def test_calibration_reader_draws_training_pairs():
    batches = calibration_batches(1, QuantConfig(n_pairs=10, batch=4))
    assert sum(len(b) for b in batches) >= 10 and batches[0].shape == (4, 2, 128, 128)
    assert batches[0].dtype == np.float32 and 0 <= batches[0].min() and batches[0].max() <= 1 and batches[0].std() > 0.01
    r = PairCalibrationReader("x", batches)
    first = r.get_next()["x"]
    while r.get_next() is not None:
        pass
    r.rewind()
    assert np.array_equal(r.get_next()["x"], first)
    with pytest.raises(InputError):
        calibration_batches(1, QuantConfig(n_pairs=0))


def test_int8_float_head_leaves_the_regression_outputs_unquantised(tmp_path):
    import onnx

    net = tiny()
    fp32 = str(tmp_path / "m.onnx")
    export_onnx(net, fp32, 1)
    q = quantize_model(fp32, 1, QuantConfig(n_pairs=16, batch=16, float_head=True), str(tmp_path / "m.int8.onnx"))
    g = onnx.load(q).graph
    dequantised = {o for n in g.node if n.op_type == "DequantizeLinear" for o in n.output}
    gemms = {n.name: n for n in g.node if n.op_type == "Gemm"}
    heads = [n for name, n in gemms.items() if "/fc2/" in name]
    others = [n for name, n in gemms.items() if "/fc2/" not in name]
    assert heads and others
    assert not any(set(n.input) & dequantised for n in heads)  # fp32 in, fp32 weights
    assert all(set(n.input) & dequantised for n in others)  # fc1 still int8 (QDQ around it)


def test_int8_is_per_channel_qdq_and_close_to_fp32(tmp_path):
    import onnx

    net = tiny()
    fp32 = str(tmp_path / "m.onnx")
    export_onnx(net, fp32, 1)
    q = quantize_model(fp32, 1, QuantConfig(n_pairs=32, batch=16), str(tmp_path / "m.int8.onnx"))
    ops = op_types(q)
    assert ops["QuantizeLinear"] > 0 and ops["DequantizeLinear"] > 0 and "GridSample" not in ops
    g = onnx.load(q).graph
    conv_w_scales = [i for i in g.initializer if i.name.endswith("_scale") and len(i.dims) == 1 and i.dims[0] > 1]
    assert conv_w_scales, "weights should carry one scale per output channel"
    x = network_input(*_frozen_inputs(64))
    a = ort_runner("a", fp32, RuntimeConfig(), "")(x)
    b = ort_runner("b", q, RuntimeConfig(), "")(x)
    # in paper px (scale x 90.5, translation x 64): int8 moves no prediction by half a pixel
    assert np.abs(a - b)[:, 0].max() * 90.5 < 0.5 and np.abs(a - b)[:, 1:].max() * 64 < 0.5
    with pytest.raises(InputError):
        quantize_model(fp32, 1, QuantConfig(quant_format="fp4"), str(tmp_path / "x.onnx"))
    with pytest.raises(DeployError):
        quantize_model(str(tmp_path / "none.onnx"), 1, QuantConfig(), str(tmp_path / "x.onnx"))


def _frozen_inputs(n):
    from prgflow.data import frozen_set

    return frozen_set("gamma1-clean", n=n).inputs(grey=True)


def test_every_fp32_runtime_agrees_with_torch(tmp_path):
    model = LoadedModel(tiny(), "tiny", 1, pretrained=False)
    x = network_input(*_frozen_inputs(4))
    cfg = RuntimeConfig(workdir=str(tmp_path))
    ref = RUNTIMES.get("torch")(model, cfg)(x)
    for name in ("ort-fp32", "ort-fp32-gridsample", "ort-fp32-nchwc"):
        assert np.abs(RUNTIMES.get(name)(model, cfg)(x) - ref).max() < 1e-4, name
    with pytest.raises(InputError):
        RUNTIMES.get("torch")(model, cfg)(x[:, :, :64])
    with pytest.raises(RegistryError):
        RUNTIMES.get("tensorrt")


def test_openvino_runtimes_agree_with_torch_and_onnxruntime(tmp_path, monkeypatch):
    pytest.importorskip("openvino")
    model = LoadedModel(tiny(), "tiny", 1, pretrained=False)
    x = network_input(*_frozen_inputs(4))
    cfg = RuntimeConfig(workdir=str(tmp_path), calibration_pairs=16)
    ref = RUNTIMES.get("torch")(model, cfg)(x)
    ov = RUNTIMES.get("openvino-fp32")(model, cfg)
    assert np.abs(ov(x) - ref).max() < 1e-4
    assert np.abs(ov(x[:1]) - ref[:1]).max() < 1e-4  # a second batch size compiles a second static model
    import prgflow.deploy.openvino_runtime as ovr

    monkeypatch.setattr(ovr, "MAX_BATCH", 3)  # larger inputs go in zero-padded chunks
    assert np.abs(RUNTIMES.get("openvino-fp32")(model, cfg)(x) - ref).max() < 1e-4
    ort8, ov8 = RUNTIMES.get("ort-int8")(model, cfg)(x), RUNTIMES.get("openvino-int8")(model, cfg)(x)
    assert np.abs(ov8 - ort8).max() < 5e-3  # the same QDQ graph; rounding may differ in the last int8 step
    assert 0 < np.abs(ov8 - ref).max() < 0.05  # int8 is not fp32, and close to it


def test_openvino_missing_is_a_clear_error(monkeypatch, tmp_path):
    import prgflow.deploy.openvino_runtime as ovr

    monkeypatch.setattr(ovr, "available", lambda: False)
    with pytest.raises(DeployError, match=r"prgflow\[openvino\]"):
        ovr.openvino_runner_fn(str(tmp_path / "m.onnx"), 1)


def test_edgetpu_report_flags_the_warp_and_the_channel_shuffle(tmp_path):
    export_onnx(tiny(), str(tmp_path / "v.onnx"), 1, ExportConfig(dynamic_batch=False, warp="gridsample"))
    rep = report_from_onnx("v", str(tmp_path / "v.onnx"))
    assert any(k.startswith("GridSample") for k in rep.unsupported)
    assert not any("more than 3" in n for n in rep.notes)
    export_onnx(tiny("shufflenet"), str(tmp_path / "s.onnx"), 1, ExportConfig(dynamic_batch=False))
    rep = report_from_onnx("s", str(tmp_path / "s.onnx"))
    assert any("non-unit dimensions" in n for n in rep.notes)


def test_time_call_measures_a_known_delay():
    t = time_call(lambda: time.sleep(0.004), warmup=1, repeats=3, round_s=0.02)
    assert 3.9 < t.median_ms < 20 and t.p10_ms <= t.median_ms <= t.p90_ms
    with pytest.raises(InputError):
        time_call(lambda: None, warmup=0, repeats=0, round_s=0.1)


def test_interleaved_timing_measures_each_callable_and_alternates_their_rounds():
    from prgflow.deploy.speed import time_interleaved

    order: list[str] = []

    def sleeper(key: str, s: float):
        def fn() -> None:
            order.append(key)
            time.sleep(s)
        return fn

    t = time_interleaved({"a": sleeper("a", 0.002), "b": sleeper("b", 0.006)}, warmup=1, repeats=3, round_s=0.012)
    assert 1.9 < t["a"].median_ms < 10 and 5.9 < t["b"].median_ms < 20 and t["b"].median_ms > t["a"].median_ms
    timed = order[4:]  # after one warm-up and one sizing call each
    switches = sum(1 for x, y in zip(timed, timed[1:]) if x != y)
    assert switches == 5  # a-round, b-round, three times: a b a b a b
    with pytest.raises(InputError):
        time_interleaved({"a": lambda: None}, warmup=0, repeats=0, round_s=0.1)


def test_speed_rows_are_consistent(tmp_path):
    cfg = SpeedConfig(models=("vanilla:small:Tx2,Sx2",), runtimes=("ort-fp32",), threads=(1,), batches=(1, 4), warmup=1,
                      repeats=2, round_s=0.01, baselines=("identity",), workdir=str(tmp_path))
    rows = run_speed(cfg)
    deep = [r for r in rows if r["kind"] == "deep"]
    assert {r["batch"] for r in deep} == {1, 4} and rows[-1]["model"] == "identity"
    for r in deep:
        for k in ("model", "runtime", "threads", "batch", "pairs_per_s", "latency_ms", "machine"):
            assert k in r
        assert r["pairs_per_s"] == pytest.approx(r["batch"] * 1e3 / r["latency_ms"])
        assert r["achieved_gflops"] == pytest.approx(r["gflop_per_pair"] * r["pairs_per_s"])
        assert r["peak_fraction"] == pytest.approx(r["achieved_gflops"] / r["sgemm_peak_gflops"])
        assert 0 < r["peak_fraction"] < 1.5  # a measured peak: a small network cannot beat it by much


def test_a_baseline_timed_before_and_after_the_networks_is_the_mean_of_both():
    from prgflow.deploy.speed import bracket

    row = dict(kind="classical", model="orb", threads=1, batch=1, calls=10)
    before = [dict(row, latency_ms=8.0, latency_p10_ms=7.5, latency_p90_ms=9.0, pairs_per_s=125.0)]
    after = [dict(row, latency_ms=6.0, latency_p10_ms=5.0, latency_p90_ms=6.5, pairs_per_s=1e3 / 6)]
    (r,) = bracket(before, after)
    assert r["latency_ms"] == 7.0 and r["pairs_per_s"] == pytest.approx(1e3 / 7) and r["calls"] == 20
    assert (r["latency_p10_ms"], r["latency_p90_ms"]) == (5.0, 9.0)
    assert (r["latency_before_ms"], r["latency_after_ms"]) == (8.0, 6.0)


def test_peak_fraction_from_known_flops_and_time():
    # 8.5 MFLOP a pair at 1.25 ms a pair (800 pairs/s) = 6.8 GFLOP/s, against a 68 GFLOP/s peak: 10 %
    assert peak_fraction(8.5e6, 1e3 / 1.25, 68.0) == pytest.approx(0.1)
    assert peak_fraction(1e9, 10.0, 20.0) == pytest.approx(0.5)
    assert np.isnan(peak_fraction(1e9, 10.0, 0.0)) and np.isnan(peak_fraction(1e9, 10.0, float("nan")))


def test_orb_ratio_is_taken_at_the_same_thread_count():
    rows = [dict(kind="deep", model="m", threads=1, pairs_per_s=730.0), dict(kind="deep", model="m", threads=2, pairs_per_s=900.0),
            dict(kind="classical", model="orb", threads=1, pairs_per_s=146.0), dict(kind="pipeline", model="p", threads=1, pairs_per_s=30.0)]
    add_orb_ratios(rows)
    assert rows[0]["x_orb"] == pytest.approx(5.0) and rows[2]["x_orb"] == pytest.approx(1.0)
    assert "x_orb" not in rows[1] and "x_orb" not in rows[3]  # no ORB row at 2 threads; the pipeline is not a pair estimator


def test_speed_pipeline_row_smoke(tmp_path):
    cfg = SpeedConfig(models=(), runtimes=(), threads=(1,), batches=(1,), baselines=(), workdir=str(tmp_path),
                      pipeline=True, pipeline_duration=0.4)
    rows = run_speed(cfg)
    (row,) = [r for r in rows if r["kind"] == "pipeline"]
    assert row["threads"] == 1 and row["frames_per_s"] > 0 and row["frames"] > 30 and np.isfinite(row["rmse_m"])
    assert row["frames_per_s"] / row["pairs_per_s"] == pytest.approx(row["frames"] / row["calls"])  # one clock, per frame and per pair
    assert set(row["seconds_per_frame_ms"]) >= {"estimator", "patches", "attitude"}
    assert "input frames/s" in rows_to_markdown(rows, "test machine")


def test_sweep_networks_grow_as_specified():
    from prgflow.models import count_params

    convs = lambda n: sum(isinstance(m, torch.nn.Conv2d) for m in n.modules())  # noqa: E731
    assert convs(vanilla_ps1(3, 4)) == 15
    assert count_params(vanilla_ps1(1, 8)) < count_params(vanilla_ps1(1, 16)) < count_params(vanilla_ps1(2, 16))
    with pytest.raises(InputError):
        vanilla_ps1(0, 4)


def test_tflite_roundtrip(tmp_path):
    pytest.importorskip("litert_torch")
    from prgflow.deploy.tflite import (compare_tensors, convert_tflite, io_types, op_output_types, quantize_tflite_int8,
                                       tflite_ops, tflite_runner)

    net = tiny(warps="Tx1,Sx1")
    path = convert_tflite(net, str(tmp_path / "m.tflite"), 1, batch=1)  # checks parity itself
    assert "CONV_2D" in tflite_ops(path) and io_types(path) == ("float32", "float32")
    x = network_input(*_frozen_inputs(3))
    with torch.no_grad():
        ref = FinalPrediction(net)(torch.from_numpy(x)).numpy()
    assert np.abs(tflite_runner("t", path, 1)(x) - ref).max() < 1e-4
    # full int8, int8 graph input and output: what the Edge TPU compiler requires
    q = quantize_tflite_int8(path, str(tmp_path / "m.int8.tflite"), calibration_batches(1, QuantConfig(n_pairs=8, batch=8)))
    assert io_types(q) == ("int8", "int8")
    assert tflite_runner("q", q, 1)(x).shape == (3, 3)
    # int8 all through the warp: the convolutions and the warp's matrix products
    types = op_output_types(q)
    assert types["CONV_2D"] == {"int8"} and types["BATCH_MATMUL"] == {"int8"}
    # the per-operator comparison: every op has its float32 twin, the input's copy is exact to a quantum
    rows = compare_tensors(path, q, x[:1])
    assert {"CONV_2D", "BATCH_MATMUL", "FULLY_CONNECTED"} <= {r["op"] for r in rows}
    assert all(np.isfinite(r["max_abs_error"]) for r in rows)
    assert rows[0]["max_abs_error"] <= rows[0]["scale"]  # the first op moves the int8 input: one rounding at most


def test_tflite_int8_of_a_shipped_model_keeps_its_accuracy(tmp_path):
    """Full int8 (int8 warp included) within the issue's 0.3 px of float32 on gamma1 (it was +10 px)."""
    pytest.importorskip("litert_torch")
    from prgflow.estimators.deploy_model import load_model
    from prgflow.evaluation.runtime_accuracy import accuracy_change
    from prgflow.deploy.tflite import convert_tflite, quantize_tflite_int8, tflite_runner

    model = load_model("vanilla4-t2s2-small-half")
    fp32 = convert_tflite(model.module, str(tmp_path / "h.tflite"), model.in_channels, batch=1)
    q = quantize_tflite_int8(fp32, str(tmp_path / "h.int8.tflite"),
                             calibration_batches(model.in_channels, QuantConfig(gamma=model.gamma)))
    (row,) = accuracy_change(tflite_runner("fp32", fp32, 1), tflite_runner("int8", q, 1), model.in_channels, 300,
                             sets=("gamma1-clean",))
    assert row["fp32_e_scale"] < 2.0 and row["fp32_e_trans"] < 2.0  # the trained model, not the identity (11.3 / 10.3)
    assert abs(row["delta_e_scale"]) <= 0.3 and abs(row["delta_e_trans"]) <= 0.3, row


def test_tflite_calibration_range_covers_every_pair() -> None:
    """A per-pair scalar (a block's shift) that changes sign from pair to pair keeps its whole spread.

    (ai-edge-quantizer's default, a moving average of each sample's extremes, gives
    such a tensor about the mean of its values as range: the int8 collapse of docs/deployment.md.)
    """
    from functools import reduce

    from prgflow.deploy.tflite import global_min_max

    shifts = [0.2, -0.15, 0.05, -0.3, 0.1]
    qsv = reduce(global_min_max, [{"min": np.array(v), "max": np.array(v)} for v in shifts])
    assert float(qsv["min"]) == -0.3 and float(qsv["max"]) == 0.2
    per_channel = global_min_max({"min": np.array([0.0, -1.0]), "max": np.array([1.0, 0.5])},
                                 {"min": np.array([-2.0, 0.0]), "max": np.array([0.5, 3.0])})
    assert per_channel["min"].tolist() == [-2.0, -1.0] and per_channel["max"].tolist() == [1.0, 3.0]


def test_a_shipped_name_exports_the_trained_weights_not_random_ones() -> None:
    from prgflow.estimators.deploy_model import load_model
    from prgflow.estimator import Estimator

    shipped = load_model("resnet4-t2s2-large")
    assert shipped.pretrained
    ref = Estimator.from_pretrained("resnet4-t2s2-large").model.state_dict()
    got = shipped.module.state_dict()
    assert all(torch.equal(got[k], ref[k]) for k in ref)
    assert not load_model("resnet:large:Tx2,Sx2").pretrained  # the explicit spec still gives random weights


def test_profilers_find_the_convolutions_and_the_warp(tmp_path):
    from prgflow.deploy.profile import PROFILERS, profile_markdown

    path = str(tmp_path / "t.onnx")
    export_onnx(tiny(), path, 1, ExportConfig(dynamic_batch=True))
    runtimes = ["onnxruntime"] + (["openvino"] if __import__("importlib").util.find_spec("openvino") else [])
    for rt in runtimes:
        rows = PROFILERS[rt](path, runs=5, warmup=2)
        ops = " ".join(r.op for r in rows)
        assert "Conv" in ops and "MatMul" in ops, (rt, ops)  # 4 blocks of convolutions, 3 separable warps
        assert all(r.us_per_run > 0 and r.nodes >= 1 for r in rows)
        assert rows == sorted(rows, key=lambda r: -r.us_per_run)
        assert "| operator |" in profile_markdown(rows, rt)
