"""Hostile input for ``prgflow estimate`` (ids ``est-``).

Images are tiny (200 x 200 px unless a case is about size) and written in each
case's folder.  Cases that reach the network use a small model written once per
session whose block heads output constant increments, so its estimate is known
exactly (``EXPECTED``) and loads in a fraction of a second; what these cases
check is the reading of the files (16-bit, float, grey / RGB / RGBA give the same
result), the strict JSON, the Lucas-Kanade refinement recovering a known shift,
and the confidence of low-texture images.
"""

from __future__ import annotations

import atexit
import functools
import json
import math
import os
import shutil
import tempfile
from pathlib import Path
from typing import Callable

import cv2
import numpy as np
import torch

from hostile.harness import Case, Outcome

EXPECTED = np.array([0.1, 1.1 * 0.05, 1.1 * -0.02])  # the small model's S(0.1) @ T(0.05, -0.02)
SHIFT_PX = (6, -4)  # known content shift of the "shifted" image pair (right, up)


# --- the session's small model ------------------------------------------------------------------


@functools.lru_cache(maxsize=1)
def tiny_model_dir() -> Path:
    """A run folder (``best.safetensors`` + ``config.json``) of a model with a known constant output."""
    from prgflow.io_utils import write_json_atomic
    from prgflow.models import create_model
    from prgflow.training.checkpoint import save_weights

    root = Path(tempfile.mkdtemp(prefix="prgflow-hostile-model-"))
    atexit.register(shutil.rmtree, str(root), True)
    model = create_model("vanilla", "small", "Tx1,Sx1")
    with torch.no_grad():
        heads = [[m for m in b.modules() if isinstance(m, torch.nn.Linear)][-1] for b in model.blocks]
        heads[0].bias.copy_(torch.tensor([0.05, -0.02]))
        heads[1].bias.copy_(torch.tensor([0.1]))
    save_weights(model, str(root / "best.safetensors"))
    write_json_atomic(str(root / "config.json"), {"arch": "vanilla", "size": "small", "warps": "Tx1,Sx1", "grey": True,
                                                 "widths": {"width": model.spec.widths.width, "hidden": model.spec.widths.hidden}})
    return root


def copy_model(tmp: Path, name: str = "model", config: object = None, last: object = None, weights: bool = True) -> Path:
    """The small model's folder copied to ``tmp/name``; ``config`` / ``last`` replace config.json / add last.json."""
    d = tmp / name
    d.mkdir()
    src = tiny_model_dir()
    if weights:
        shutil.copy2(src / "best.safetensors", d / ("best.safetensors" if last is None else "step.safetensors"))
    cfg = json.loads((src / "config.json").read_text()) if config is None else config
    (d / "config.json").write_text(json.dumps(cfg))
    if last is not None:
        (d / "last.json").write_text(json.dumps(last))
    return d


# --- images -------------------------------------------------------------------------------------


def textured(size: int = 200, seed: int = 0) -> np.ndarray:
    """Grey uint8 texture: noise smoothed over about 2 px (LK and the ZNCC lock on it)."""
    noise = np.random.default_rng(seed).uniform(0, 255, (size, size)).astype(np.float32)
    img = cv2.GaussianBlur(noise, (0, 0), 1.5)
    img = (img - img.min()) / (img.max() - img.min()) * 255
    return np.round(img).astype(np.uint8)


def ramp(size: int = 200) -> np.ndarray:
    """Grey uint8 horizontal ramp: no structure along y, and zoom + shift only rescale it."""
    return np.tile(np.round(np.linspace(0, 255, size)).astype(np.uint8), (size, 1))


def smooth_large(size: int = 1024) -> np.ndarray:
    """The centre of a hugely upscaled frame: a 6 x 6 grid of grey levels, bicubically upscaled."""
    small = np.random.default_rng(3).uniform(40, 215, (6, 6)).astype(np.float32)
    return np.clip(cv2.resize(small, (size, size), interpolation=cv2.INTER_CUBIC), 0, 255).astype(np.uint8)


def write_image(path: Path, img: np.ndarray) -> None:
    """Write ``img`` (grey ``[H, W]``, or RGB(A) ``[H, W, 3|4]`` in RGB order) with OpenCV."""
    if img.ndim == 3 and img.shape[-1] == 3:
        img = cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
    elif img.ndim == 3 and img.shape[-1] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_RGBA2BGRA)
    assert cv2.imwrite(str(path), img), path


def images(a: Callable[[], np.ndarray], b: Callable[[], np.ndarray] | None = None,
           names: tuple[str, str] = ("a.png", "b.png")) -> Callable[[Path], None]:
    """Setup: write image ``a()`` and ``b()`` (default: the same) under ``names``."""

    def setup(tmp: Path) -> None:
        write_image(tmp / names[0], a())
        write_image(tmp / names[1], (b or a)())

    return setup


def float_tiff(edit: Callable[[np.ndarray], None] | None = None, scale: float = 1 / 255) -> Callable[[Path], None]:
    """Setup: ``a.tif`` = the texture as float32 times ``scale``, then ``edit`` applied in place; ``b.png`` the texture."""

    def setup(tmp: Path) -> None:
        img = textured().astype(np.float32) * scale
        if edit is not None:
            edit(img)
        write_image(tmp / "a.tif", img)
        write_image(tmp / "b.png", textured())

    return setup


def with_model(setup: Callable[[Path], None], **kw) -> Callable[[Path], None]:
    def both(tmp: Path) -> None:
        setup(tmp)
        copy_model(tmp, **kw)

    return both


def _set(index: tuple[int, int], value: float) -> Callable[[np.ndarray], None]:
    def edit(img: np.ndarray) -> None:
        img[index] = value

    return edit


def write_bytes(name: str, data: bytes) -> Callable[[Path], None]:
    def setup(tmp: Path) -> None:
        (tmp / name).write_bytes(data)
        write_image(tmp / "b.png", textured())

    return setup


def _png_bytes() -> bytes:
    ok, buf = cv2.imencode(".png", textured())
    return buf.tobytes()


def _fifo(tmp: Path) -> None:
    os.mkfifo(tmp / "a.png")
    write_image(tmp / "b.png", textured())


def _folder(tmp: Path) -> None:
    (tmp / "shots.png").mkdir()
    write_image(tmp / "b.png", textured())


# --- checks -------------------------------------------------------------------------------------


def _json(outcome: Outcome) -> dict:
    """The one strict JSON line (NaN / Infinity refused)."""
    def refuse(token: str) -> float:
        raise AssertionError(f"non-JSON number {token} in --json output")

    return json.loads(outcome.stdout.strip(), parse_constant=refuse)


def expect_json(conf_below: float | None = None, conf_above: float | None = None) -> Callable[[Path, Outcome], None]:
    """The small model's known estimate, strict JSON, and the confidence in the stated range."""

    def check(tmp: Path, outcome: Outcome) -> None:
        res = _json(outcome)
        assert np.allclose([res["s"], res["tx"], res["ty"]], EXPECTED, atol=1e-6), res
        scale = res["patch_source_px"] / 128  # input px per patch px (--fit resize)
        assert math.isclose(res["tx_px"], 150 * EXPECTED[1] * scale, abs_tol=1e-4), res
        assert 0.0 <= res["confidence"] <= 1.0
        if conf_below is not None:
            assert res["confidence"] < conf_below, res
        if conf_above is not None:
            assert res["confidence"] > conf_above, res

    return check


@functools.lru_cache(maxsize=1)
def reference_8bit() -> dict:
    """What the 8-bit grey texture, given twice, gives with the small model (computed once a session)."""
    from prgflow.estimation_images import estimate_images

    path = tiny_model_dir() / "texture.png"
    write_image(path, textured())
    return estimate_images(str(path), str(path), model=str(tiny_model_dir()), refine=False)


def same_as_8bit(tmp: Path, outcome: Outcome) -> None:
    """The converted image gives exactly what its 8-bit grey original gives (reading is lossless here)."""
    res = _json(outcome)
    ref = reference_8bit()
    for key in ("s", "tx", "ty", "confidence"):
        assert math.isclose(res[key], ref[key], abs_tol=1e-9), (key, res[key], ref[key])


def known_shift(tmp: Path, outcome: Outcome) -> None:
    """LK from the small model's (wrong) start recovers the known shift to a tenth of a pixel, confidently."""
    res = _json(outcome)
    assert abs(res["tx_px"] - SHIFT_PX[0]) < 0.1 and abs(res["ty_px"] - SHIFT_PX[1]) < 0.1, res
    assert abs(res["s"]) < 1e-3, res
    assert res["confidence"] > 0.9, res


def _shifted() -> np.ndarray:
    """The texture with its content moved by ``SHIFT_PX`` (x right, y down): I2(x) = I1(x - d)."""
    m = np.float32([[1, 0, SHIFT_PX[0]], [0, 1, SHIFT_PX[1]]])
    return cv2.warpAffine(textured(), m, (200, 200), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)


# --- the table ----------------------------------------------------------------------------------

E = ("estimate", "{tmp}/a.png", "{tmp}/b.png")  # with the shipped model: every error fires before it loads
M = ("--model", "{tmp}/model", "--no-refine")  # the small model's own estimate (the "-refined" cases add --refine)
MJ = (*M, "--json")
TEX = images(textured)
RGB = lambda: np.repeat(textured()[..., None], 3, axis=-1)  # noqa: E731
RGBA = lambda: np.concatenate([RGB(), np.random.default_rng(9).integers(0, 256, (200, 200, 1), dtype=np.uint8)], -1)  # noqa: E731

_cuda = torch.cuda.is_available()
_mps = bool(getattr(torch.backends, "mps", None) and torch.backends.mps.is_available())

CASES = [
    # files that are not images
    Case("est-folder-as-image", "estimate", ("estimate", "{tmp}/shots.png", "{tmp}/b.png"), _folder, match=r"shots\.png.*is a folder"),
    Case("est-missing-file", "estimate", E, images(textured, names=("x.png", "b.png")), match=r"a\.png.*not found"),
    Case("est-empty-file", "estimate", E, write_bytes("a.png", b""), match=r"a\.png.*empty \(0 bytes\)"),
    Case("est-text-file", "estimate", E, write_bytes("a.png", b"not an image\n"), match=r"a\.png.*cannot decode|a\.png.*not an image"),
    Case("est-random-bytes", "estimate", E, write_bytes("a.png", bytes(np.random.default_rng(1).integers(0, 256, 4096, dtype=np.uint8))),
         match=r"a\.png.*not an image"),
    Case("est-truncated-png", "estimate", E, write_bytes("a.png", _png_bytes()[:3000]), match=r"a\.png.*not an image"),
    Case("est-fifo", "estimate", E, _fifo, match=r"a\.png.*not a regular file"),
    Case("est-empty-path", "estimate", ("estimate", "", "{tmp}/b.png"), TEX, match=r"image1.*empty path"),
    # float images: NaN, inf, outside [0, 1] are refused; in [0, 1] they read like the 8-bit original
    Case("est-float-nan", "estimate", ("estimate", "{tmp}/a.tif", "{tmp}/b.png"), float_tiff(_set((5, 7), np.nan)), match=r"a\.tif.*: 1 pixel is NaN or infinite"),
    Case("est-float-inf", "estimate", ("estimate", "{tmp}/a.tif", "{tmp}/b.png"), float_tiff(_set((0, 0), np.inf)), match=r"a\.tif.*NaN or infinite"),
    Case("est-float-one-pixel-1.5", "estimate", ("estimate", "{tmp}/a.tif", "{tmp}/b.png"), float_tiff(_set((9, 9), 1.5)),
         match=r"a\.tif.*\[0, 1\.5\], outside \[0, 1\]"),
    Case("est-float-0-255", "estimate", ("estimate", "{tmp}/a.tif", "{tmp}/b.png"), float_tiff(scale=1.0), match=r"a\.tif.*outside \[0, 1\]"),
    Case("est-float-negative", "estimate", ("estimate", "{tmp}/a.tif", "{tmp}/b.png"), float_tiff(_set((1, 1), -0.25)), match=r"outside \[0, 1\]"),
    Case("est-int32-tiff", "estimate", ("estimate", "{tmp}/a.tif", "{tmp}/b.png"),
         images(lambda: textured().astype(np.int32), textured, ("a.tif", "b.png")), match=r"a\.tif.*int32 samples are not supported"),
    Case("est-int16-tiff", "estimate", ("estimate", "{tmp}/a.tif", "{tmp}/b.png"),
         images(lambda: textured().astype(np.int16), textured, ("a.tif", "b.png")), match=r"int16 samples are not supported"),
    Case("est-float-ok", "estimate", ("estimate", "{tmp}/a.tif", "{tmp}/b.png", *MJ), with_model(float_tiff()), expect="ok", check=same_as_8bit),
    # 16-bit, grey, RGB and RGBA read the same
    Case("est-16bit-png", "estimate", (*E, *MJ), with_model(images(lambda: textured().astype(np.uint16) * 257)), expect="ok", check=same_as_8bit),
    Case("est-rgb-png", "estimate", (*E, *MJ), with_model(images(RGB)), expect="ok", check=same_as_8bit),
    Case("est-rgba-png", "estimate", (*E, *MJ), with_model(images(RGBA)), expect="ok", check=same_as_8bit),
    Case("est-16bit-rgba-png", "estimate", (*E, *MJ), with_model(images(lambda: RGBA().astype(np.uint16) * 257)), expect="ok", check=same_as_8bit),
    # sizes
    Case("est-1xN-crop", "estimate", E, images(lambda: textured()[:1]), match=r"200x1 px; --fit crop needs at least 128 x 128"),
    Case("est-1xN-resize", "estimate", (*E, "--fit", "resize"), images(lambda: textured()[:, :1]), match=r"1x200 px, too small"),
    Case("est-too-small-crop", "estimate", E, images(lambda: textured(100)), match=r"100x100 px.*try --fit resize"),
    Case("est-size-mismatch", "estimate", E, images(textured, lambda: textured(150)), match=r"200x200 but .*150x150.*same size"),
    Case("est-small-resize-ok", "estimate", (*E, "--fit", "resize", *MJ), with_model(images(lambda: textured(64))), expect="ok", check=expect_json()),
    # options
    Case("est-fit-unknown", "estimate", (*E, "--fit", "stretch"), TEX, match=r"--fit: invalid choice"),
    Case("est-device-gpu0", "estimate", (*E, "--device", "gpu0"), TEX, match=r"device 'gpu0' is not a device name; available here: cpu"),
    Case("est-device-garbage", "estimate", (*E, "--device", "banana!"), TEX, match=r"device 'banana!'.*available"),
    Case("est-device-cuda99", "estimate", (*E, "--device", "cuda:99"), TEX, match=r"device 'cuda:99' is not available.*available: cpu"),
    *([] if _cuda else [Case("est-device-cuda-cpu-build", "estimate", (*E, "--device", "cuda"), TEX, match=r"'cuda' is not available")]),
    *([] if _mps else [Case("est-device-mps", "estimate", (*E, "--device", "mps"), TEX, match=r"'mps' is not available")]),
    Case("est-device-cpu-ok", "estimate", (*E, *MJ, "--device", "CPU"), with_model(TEX), expect="ok", check=expect_json()),
    Case("est-unknown-model", "estimate", (*E, "--model", "resnet9-nope"), TEX, match=r"unknown estimator 'resnet9-nope'; known: .*shipped networks: resnet4-t2s2-large"),
    Case("est-model-config-list", "estimate", (*E, *M), with_model(TEX, config=["arch", "vanilla"]), match=r"config\.json holds a JSON list"),
    Case("est-model-config-no-arch", "estimate", (*E, *M), with_model(TEX, config={"size": "small", "warps": "Tx1,Sx1"}), match=r"lacks 'arch'"),
    Case("est-model-last-no-weights", "estimate", (*E, *M), with_model(TEX, last={"step": 3}), match=r"last\.json lacks 'weights'"),
    Case("est-model-is-an-image", "estimate", (*E, "--model", "{tmp}/a.png"), TEX, match=r"a\.png is not a model"),
    Case("est-model-empty-folder", "estimate", (*E, *M), with_model(TEX, weights=False),
         match=r"holds no model\.safetensors, best\.safetensors or last\.json"),
    # results: strict JSON, a known shift, and no confidence without texture
    Case("est-json-strict", "estimate", (*E, *MJ), with_model(TEX), expect="ok", check=expect_json()),
    Case("est-known-shift-refined", "estimate", (*E, *MJ, "--refine"), with_model(images(textured, _shifted)), expect="ok", check=known_shift),
    Case("est-identical-ramp", "estimate", (*E, *MJ), with_model(images(ramp)), expect="ok", check=expect_json(conf_below=0.5)),
    Case("est-identical-ramp-refined", "estimate", (*E, *MJ, "--refine"), with_model(images(ramp)), expect="ok",
         check=lambda tmp, out: _below_half(_json(out))),
    Case("est-identical-upscaled-frame", "estimate", (*E, *MJ), with_model(images(smooth_large)), expect="ok", check=expect_json(conf_below=0.5)),
    Case("est-identical-flat", "estimate", (*E, *MJ), with_model(images(lambda: np.full((200, 200), 128, np.uint8))), expect="ok",
         check=expect_json(conf_below=0.01)),
]


def _below_half(res: dict) -> None:
    assert res["confidence"] < 0.5, res
