"""The half-resolution SWAP variant (``-half``), the bf16 runtime and ``prgflow bench accuracy``."""

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from prgflow.cli.main import main
from prgflow.deploy.graph import DeployNet
from prgflow.deploy.loading import LoadedModel
from prgflow.estimators.deploy_model import load_model
from prgflow.deploy.onnx_export import ExportConfig, export_onnx
from prgflow.evaluation.runtime_accuracy import runtime_accuracy
from prgflow.deploy.runtimes import RUNTIMES
from prgflow.deploy.runner import RuntimeConfig, network_input
from prgflow.errors import ConfigError, PRGFlowError
from prgflow.estimator import Estimator
from prgflow.models import ARCHS, create_model, spec_from_name
from prgflow.models.blocks.registry import STAGE_MULTIPLIERS, stage_multipliers
from prgflow.models.budget import Widths, budget_params, count_flops, count_params
from prgflow.training import TrainConfig, config_from_dict, train

torch.set_num_threads(1)


def tiny_half(seed=0):
    torch.manual_seed(seed)
    net = create_model("vanilla", "small", "Tx2,Sx2", widths=Widths(4, 8), resolution=64).eval()
    with torch.no_grad():
        for blk in net.blocks:
            blk[-1].fc2.weight.normal_(0, 0.3)  # warps between blocks that are not identities
    return net


def test_stage_count_follows_the_working_resolution():
    assert stage_multipliers(128) == STAGE_MULTIPLIERS and len(STAGE_MULTIPLIERS) == 5  # 128 -> 4 px
    assert stage_multipliers(64) == STAGE_MULTIPLIERS[:4]  # 64 -> 4 px
    for bad in (100, 256, 2):
        with pytest.raises(ConfigError):
            stage_multipliers(bad)


@pytest.mark.parametrize("arch", ARCHS[:5])
def test_half_models_fill_the_small_budget_at_a_fraction_of_the_flops(arch):
    full = create_model(arch, "small")
    half = create_model(arch, "small", resolution=64)
    assert 0.95 * budget_params("small") < count_params(half) <= budget_params("small")
    assert count_flops(half, 1) < 0.65 * count_flops(full, 1)
    assert half.spec.name == f"{arch}4-t2s2-small-half" and spec_from_name(half.spec.name).resolution == 64
    preds = half(torch.rand(2, 2, 128, 128))  # the input stays a 128 px pair
    assert len(preds) == 4 and preds[-1].shape == (2, 3)
    assert half.spec.widths.width % 4 == 0  # channel counts aligned to the vector registers
    with pytest.raises(ConfigError):
        create_model(arch, "small", resolution=96)


def test_width_solver_keeps_to_multiples_and_fills_the_budget():
    from prgflow.models.budget import solve_widths

    class Fake(torch.nn.Module):  # parameters = 1000 width + 10 hidden
        def __init__(self, w, h):
            super().__init__()
            self.p = torch.nn.Parameter(torch.zeros(1000 * w + 10 * h))

    limit = budget_params("small")  # 207,500
    plain = solve_widths(Fake, "small")
    assert plain.width == (limit - 10 * 32) // 1000  # widest at the default FC width (32)
    aligned = solve_widths(Fake, "small", multiple=8, fit_hidden=16)
    assert aligned.width % 8 == 0 and aligned.width == (limit - 160) // 1000 // 8 * 8
    assert limit - 10 <= 1000 * aligned.width + 10 * aligned.hidden <= limit  # the FC fills what is left
    with pytest.raises(ConfigError):
        solve_widths(Fake, "small", min_width=4000, multiple=8)


def test_half_deploy_graph_and_onnx_export_reproduce_the_network(tmp_path):
    net = tiny_half()
    x = torch.rand(3, 2, 128, 128)
    with torch.no_grad():
        ref = net(x)[-1]
        assert ref.abs().max() > 0.01
        assert torch.allclose(DeployNet(net)(x), ref, atol=1e-5)
    rep = export_onnx(net, str(tmp_path / "h.onnx"), 1, ExportConfig(dynamic_batch=True))
    assert rep.parity_max_abs < 1e-4 and "GridSample" not in rep.op_types and rep.op_types["AveragePool"] == 1


def test_half_resolution_sees_what_full_resolution_sees_at_half_scale():
    # the same content shifted by 4 px at 128 px is a 2 px shift at 64 px: the half model's first block sees
    # exactly the pooled images (a shift by an even number of pixels commutes with 2 x 2 pooling)
    net = tiny_half()
    img = torch.rand(1, 1, 136, 136)
    p1, p2 = img[..., 4:132, 4:132], img[..., 4:132, 8:136]
    seen = []
    net.blocks[0][0].register_forward_hook(lambda _m, inp, _o: seen.append(inp[0]))
    with torch.no_grad():
        net(torch.cat([p1, p2], 1))
    a, b = seen[0][0, 0], seen[0][0, 1]  # standardised pooled P1, P2 (64 px)
    assert a.shape == (64, 64)
    # equal up to each patch's own standardisation (an affine map): correlation 1
    r = torch.corrcoef(torch.stack([a[:, 2:].flatten(), b[:, :-2].flatten()]))[0, 1]
    assert r > 0.99999, r


def test_half_names_load_as_random_speed_models():
    for spec in ("vanilla:small:Tx2,Sx2:half", "vanilla:small:PSx1:half", "squeezenet4-t2s2-small-half"):
        m = load_model(spec)
        assert not m.pretrained and m.module.resolution == 64 and m.name.endswith("-half")
    shipped = load_model("vanilla1-ps1-small-half")  # the shipped one-block network, the same name as PSx1's spec
    assert shipped.pretrained and shipped.module.resolution == 64
    assert shipped.file_stem() != load_model("vanilla:small:PSx1:half").file_stem()  # their exports never collide
    with pytest.raises(ConfigError, match="half"):
        load_model("vanilla:small:Tx2,Sx2:quarter")
    with pytest.raises(PRGFlowError):  # a mistyped shipped name is an error, not a random network
        load_model("resnet4-t2s2-large-dax")


def test_a_trained_half_model_reloads_at_half_resolution(tmp_path):
    with pytest.raises(ConfigError, match="resolution"):
        config_from_dict({"resolution": 100})
    cfg = TrainConfig(arch="vanilla", size="small", warps="PSx1", resolution=64, source="embedded:train",
                      val_source="embedded:train", val_pairs=8, batch_size=4, max_steps=6, steps_per_epoch=6,
                      checkpoint_every=6, log_every=3, threads=1, tensorboard=False, out_dir=str(tmp_path / "run"))
    train(cfg, progress=False)
    est = Estimator.from_pretrained(str(tmp_path / "run"))
    assert est.spec.resolution == 64 and est.model.resolution == 64 and est.spec.name == "vanilla1-ps1-small-half"


def test_bf16_runtime_is_close_to_fp32(tmp_path):
    pytest.importorskip("openvino")
    from prgflow.data import frozen_set

    model = LoadedModel(tiny_half(), "tiny-half", 1, pretrained=False)
    x = network_input(*frozen_set("gamma1-clean", n=4).inputs(grey=True))
    cfg = RuntimeConfig(workdir=str(tmp_path))
    ref = RUNTIMES.get("torch")(model, cfg)(x)
    bf16 = RUNTIMES.get("openvino-bf16")(model, cfg)
    assert "bf16" in bf16.notes
    assert np.abs(bf16(x) - ref).max() < 0.05  # 8 mantissa bits: close, not equal (equal where no bf16 unit)


def test_runtime_accuracy_measures_known_errors():
    from prgflow.data import frozen_set

    fs = frozen_set("gamma1-clean", n=32)
    identity = lambda x: np.zeros((len(x), 3))  # noqa: E731
    truth = lambda x: fs.labels.astype(np.float64)  # noqa: E731
    rows = runtime_accuracy({"identity": identity, "truth": truth}, 1, n=32, sets=("gamma1-clean",))
    ident, perfect = rows
    assert ident["delta_e_scale"] == 0 and ident["e_scale"] > 1 and ident["within_limit"]
    assert perfect["e_scale"] == pytest.approx(0, abs=1e-9) and perfect["e_trans"] == pytest.approx(0, abs=1e-9)
    assert perfect["delta_e_scale"] == pytest.approx(-ident["e_scale"]) and perfect["within_limit"]
    rows = runtime_accuracy({"truth": truth, "identity": identity}, 1, n=32, sets=("gamma1-clean",))
    assert not rows[1]["within_limit"]  # worse than the reference by more than 0.3 px


def test_bench_accuracy_cli(tmp_path, capsys):
    out = tmp_path / "acc.json"
    assert main(["bench", "accuracy", "resnet4-t2s2-small", "--runtimes", "ort-fp32,torch", "--pairs", "8",
                 "--sets", "gamma1-clean", "--threads", "1", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "| gamma1-clean | torch |" in text and "+0.00 | +0.00 | yes" in text
    assert out.exists()
    assert main(["bench", "accuracy", "resnet4-t2s2-small", "--runtimes", "tensorrt"]) != 0
    assert "unknown runtime" in capsys.readouterr().err


def test_models_pretrained_shows_the_held_out_photographs_not_the_procedural_rows(capsys):
    assert main(["models", "--pretrained"]) == 0
    lines = {ln.split()[0]: ln for ln in capsys.readouterr().out.splitlines() if ln.strip()}
    for m in Estimator.list_pretrained():
        test = [e for e in m["eval"] if e["set"] == "gamma1-clean" and e.get("source", "embedded:test") == "embedded:test"]
        assert test, m["name"]
        assert f"gamma1 {test[0]['e_scale']:5.2f}/{test[0]['e_trans']:5.2f}" in lines[m["name"]], m["name"]
    half = [m for m in Estimator.list_pretrained() if m["name"] == "vanilla4-t2s2-small-half"]
    assert half and half[0]["resolution"] == 64


def test_warm_start_steps_add_up_along_the_chain(tmp_path):
    import json

    from prgflow.training.publish import warm_start_steps

    first, second = tmp_path / "a", tmp_path / "b"
    first.mkdir()
    second.mkdir()
    (first / "config.json").write_text(json.dumps({"trained_steps": 100}))
    (second / "config.json").write_text(json.dumps({"trained_steps": 40, "warm_start_steps": 100}))
    assert warm_start_steps(str(first / "model.safetensors")) == 100
    assert warm_start_steps(str(second / "model.safetensors")) == 140
    assert warm_start_steps("") == 0 and warm_start_steps(str(tmp_path / "none" / "m.safetensors")) == 0
