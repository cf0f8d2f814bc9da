"""The public inference API and the estimate command."""

import json
import re

import cv2
import numpy as np
import pytest
import torch

from prgflow.cli.main import main
from prgflow.data.frozen import frozen_set
from prgflow.errors import CheckpointError, InputError
from prgflow.estimator import Estimator
from prgflow.io_utils import write_json_atomic
from prgflow.metrics import summarize
from prgflow.models import create_model
from prgflow.training.checkpoint import save_weights

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory):
    """A run folder with a known model: block heads output constant increments."""
    d = tmp_path_factory.mktemp("run")
    model = create_model("vanilla", "small", "Tx1,Sx1")
    with torch.no_grad():
        heads = [[m for m in b.modules() if isinstance(m, torch.nn.Linear)][-1] for b in model.blocks]
        heads[0].bias.copy_(torch.tensor([0.05, -0.02]))
        heads[1].bias.copy_(torch.tensor([0.1]))
    save_weights(model, str(d / "best.safetensors"))
    write_json_atomic(str(d / "config.json"), {"arch": "vanilla", "size": "small", "warps": "Tx1,Sx1", "grey": True,
                                               "widths": {"width": model.spec.widths.width, "hidden": model.spec.widths.hidden}})
    return d


EXPECTED = np.array([0.1, 1.1 * 0.05, 1.1 * -0.02])  # S(0.1) @ T(0.05, -0.02)


@pytest.mark.parametrize("shape,dtype", [((128, 128), np.uint8), ((128, 128, 1), np.uint16), ((3, 128, 128, 3), np.float32),
                                         ((2, 2, 128, 128), np.float64)])
def test_estimate_shapes_and_dtypes(model_dir, shape, dtype):
    est = Estimator.from_pretrained(str(model_dir))
    rng = np.random.default_rng(0)
    hi = {np.uint8: 255, np.uint16: 65535}.get(dtype, 1.0)
    a = (rng.uniform(0, hi, size=shape)).astype(dtype)
    out = est.estimate(a, a)
    lead = shape[:-3] if shape[-1] in (1, 3) and len(shape) >= 3 and shape[-2] == 128 else shape[:-2]
    assert out.shape == (*lead, 3)
    assert np.allclose(out.reshape(-1, 3), EXPECTED, atol=1e-6)


def test_bad_inputs(model_dir):
    est = Estimator.from_pretrained(str(model_dir))
    with pytest.raises(InputError, match=r"shape \(64, 64\).*128, 128.*estimation_images\.estimate_images"):
        est.estimate(np.zeros((64, 64), np.uint8), np.zeros((64, 64), np.uint8))
    with pytest.raises(InputError, match="same shape"):
        est.estimate(np.zeros((128, 128), np.uint8), np.zeros((2, 128, 128), np.uint8))
    bad = np.zeros((128, 128), np.float32)
    bad[3, 3] = np.nan
    with pytest.raises(InputError, match="NaN"):
        est.estimate(bad, bad)
    with pytest.raises(InputError, match="dtype"):
        est.estimate(np.zeros((128, 128), np.int64), np.zeros((128, 128), np.int64))
    with pytest.raises(CheckpointError, match="no pretrained model"):
        Estimator.from_pretrained("no-such-model")


def test_pixels_convention():
    px = Estimator.to_pixels(np.array([0.1, 0.2, -0.1]))
    assert np.allclose(px, [0.1, 30.0, -15.0])  # one crop-normalised unit = 150 px


def test_estimate_cli(model_dir, tmp_path, capsys):
    img = (np.random.default_rng(1).uniform(0, 255, (200, 300, 3))).astype(np.uint8)
    cv2.imwrite(str(tmp_path / "a.png"), img)
    cv2.imwrite(str(tmp_path / "b.png"), img)
    cv2.imwrite(str(tmp_path / "small.png"), img[:100, :100])
    assert main(["estimate", str(tmp_path / "a.png"), str(tmp_path / "b.png"), "--model", str(model_dir), "--no-refine", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert np.allclose([res["s"], res["tx"], res["ty"]], EXPECTED, atol=1e-6)
    assert res["tx_px"] == pytest.approx(150 * EXPECTED[1], abs=1e-4)
    assert main(["estimate", str(tmp_path / "a.png"), str(tmp_path / "small.png"), "--model", str(model_dir)]) == 2
    assert "same size" in capsys.readouterr().err
    assert main(["estimate", str(tmp_path / "a.png"), str(tmp_path / "missing.png"), "--model", str(model_dir)]) == 2
    assert "not found" in capsys.readouterr().err


PRETRAINED = [p["name"] for p in Estimator.list_pretrained()]


@pytest.mark.parametrize("name", PRETRAINED)
def test_shipped_models_beat_identity(name):
    """Every shipped model, on held-out test pairs of its training range, is clearly better than identity."""
    est = Estimator.from_pretrained(name)
    gamma = "gamma2" if "gamma2" in str(est.meta.get("gamma")) else "gamma1"
    fs = frozen_set(f"{gamma}-clean", 120)
    p1, p2 = fs.inputs(grey=est.grey)
    pred = est.estimate(p1, p2)
    ours = summarize(pred, fs.labels)
    ident = summarize(np.zeros_like(fs.labels), fs.labels)
    assert ours.e_scale + ours.e_trans < 0.8 * (ident.e_scale + ident.e_trans)
    # the eval numbers shipped beside the weights cover the standard sets
    shipped = {r["set"] for r in Estimator.list_pretrained()[PRETRAINED.index(name)]["eval"]}
    assert {"gamma1-clean", "gamma1-da", "gamma2-clean", "gamma2-da"} <= shipped


def test_one_patch_rule_for_both_paths(model_dir):
    """estimate and estimate_with_confidence accept and refuse the same inputs (uint16 included)."""
    est = Estimator.from_pretrained(str(model_dir))
    a = np.random.default_rng(2).integers(0, 256, (128, 128), dtype=np.uint8)
    for call in (est.estimate, lambda x, y: est.estimate_with_confidence(x, y, refine=False)):
        h8, h16 = call(a, a), call(a.astype(np.uint16) * 257, a.astype(np.uint16) * 257)
        flat = lambda r: np.concatenate([np.ravel(x) for x in (r if isinstance(r, tuple) else (r,))])  # noqa: E731
        assert np.allclose(flat(h8), flat(h16), atol=1e-6)
        for bad, msg in [(a.astype(np.float32) / 255 - 0.5, r"outside \[0, 1\]"), (np.zeros((0, 128, 128), np.uint8), "no patches"),
                         (a.astype(np.int32), "dtype int32"), (a[None, :64], r"shape \(1, 64, 128\)")]:
            with pytest.raises(InputError, match=msg):
                call(bad, bad)
    with pytest.raises(InputError, match="batch_size"):
        est.estimate(a, a, batch_size=0)


def test_device_strings_are_checked(model_dir):
    from prgflow.estimator import resolve_device

    assert resolve_device("cpu") == torch.device("cpu") and resolve_device(" CPU ") == torch.device("cpu")
    assert resolve_device(None).type in ("cpu", "cuda")
    for bad in ("gpu0", "cuda:99", "banana") + (() if torch.cuda.is_available() else ("cuda",)):
        with pytest.raises(InputError, match=f"device '{bad}'.*available"):
            Estimator.from_pretrained(str(model_dir), device=bad)


def test_malformed_model_folders_are_clear_errors(model_dir, tmp_path):
    import shutil

    for name, cfg, last, msg in [("list", [1], None, "holds a JSON list"), ("noarch", {"size": "small"}, None, "lacks 'arch', 'warps'"),
                                 ("nolast", None, {"step": 1}, "lacks 'weights'")]:
        d = tmp_path / name
        d.mkdir()
        (d / "config.json").write_text(json.dumps(cfg if cfg is not None else json.loads((model_dir / "config.json").read_text())))
        if last is None:
            shutil.copy(model_dir / "best.safetensors", d / "best.safetensors")
        else:
            (d / "last.json").write_text(json.dumps(last))
        with pytest.raises(CheckpointError, match=msg):
            Estimator.from_pretrained(str(d))


def test_estimate_cli_refuses_bad_float_images_and_prints_strict_json(model_dir, tmp_path, capsys):
    img = (np.random.default_rng(1).uniform(0, 1, (200, 200))).astype(np.float32)
    cv2.imwrite(str(tmp_path / "ok.tif"), img)
    for name, value, msg in [("nan.tif", np.nan, "1 pixel is NaN or infinite"), ("big.tif", 1.5, r"outside \[0, 1\]")]:
        bad = img.copy()
        bad[3, 4] = value
        cv2.imwrite(str(tmp_path / name), bad)
        assert main(["estimate", str(tmp_path / name), str(tmp_path / "ok.tif"), "--model", str(model_dir)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and name in err[0] and re.search(msg, err[0]), err
    (tmp_path / "folder.png").mkdir()
    assert main(["estimate", str(tmp_path / "folder.png"), str(tmp_path / "ok.tif"), "--model", str(model_dir)]) == 2
    assert "is a folder" in capsys.readouterr().err
    assert main(["estimate", str(tmp_path / "ok.tif"), str(tmp_path / "ok.tif"), "--model", str(model_dir), "--no-refine", "--json"]) == 0
    res = json.loads(capsys.readouterr().out, parse_constant=lambda c: pytest.fail(f"non-JSON {c}"))
    assert np.allclose([res["s"], res["tx"], res["ty"]], EXPECTED, atol=1e-6)


def test_identical_huge_smooth_frames_are_not_trusted(tmp_path, capsys):
    """Two identical 8000 x 8000 frames (the centre 128 px is smooth): the shipped network is wrong, and says so."""
    small = np.random.default_rng(3).uniform(40, 215, (6, 6)).astype(np.float32)
    big = np.clip(cv2.resize(small, (8000, 8000), interpolation=cv2.INTER_CUBIC), 0, 255).astype(np.uint8)
    cv2.imwrite(str(tmp_path / "a.png"), big, [cv2.IMWRITE_PNG_COMPRESSION, 1])
    del big
    assert main(["estimate", str(tmp_path / "a.png"), str(tmp_path / "a.png"), "--json", "--device", "cpu"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert abs(res["s"]) > 0.02  # the wrong zoom it reports on identical frames ...
    assert res["confidence"] < 0.5  # ... is no longer certified (0.99 before)
