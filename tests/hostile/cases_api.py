"""Hostile input for the Python API (ids ``api-``): ``Estimator``, ``estimate_with_confidence``,
``estimate_images`` and the classical baselines' ``estimate``.

One patch rule holds for ``Estimator.estimate`` and ``estimate_with_confidence``
(``prgflow.estimator.PATCH_RULE``): ``[..., 128, 128]`` or ``[..., 128, 128, 1|3]``,
uint8, uint16 or float in [0, 1], finite, at least one patch, ``p1`` and ``p2``
of one shape.  The shipped network is loaded once a session (on the CPU); the
"ok" cases check known truth: a synthesised pair with a known warp is recovered,
uint16 reads as its uint8 original, and identical low-texture patches (a ramp, a
heavy blur, the centre of a hugely upscaled frame) get a confidence below 0.5
from the network alone and refined.
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any, Callable

import cv2
import numpy as np
import torch

from hostile.cases_estimate import copy_model, float_tiff, images, ramp, smooth_large, textured
from hostile.harness import Case

NET = "resnet4-t2s2-large"


@functools.lru_cache(maxsize=1)
def net():
    from prgflow.estimator import Estimator

    return Estimator.from_pretrained(NET, device="cpu")


def patch(size: int = 128, seed: int = 0) -> np.ndarray:
    return textured(200, seed)[36 : 36 + size, 36 : 36 + size]


def estimate(p1: Any, p2: Any = None, **kw) -> Callable[[Path], Any]:
    return lambda tmp: net().estimate(p1, p1 if p2 is None else p2, **kw)


def with_conf(p1: Any, p2: Any = None, refine: bool = False) -> Callable[[Path], Any]:
    return lambda tmp: net().estimate_with_confidence(p1, p1 if p2 is None else p2, refine=refine)


def baseline(name: str, p1: Any, p2: Any = None) -> Callable[[Path], Any]:
    from prgflow.baselines import get_baseline

    return lambda tmp: get_baseline(name).estimate(p1, p1 if p2 is None else p2)


def load(model: str = "{tmp}/model", device: Any = None) -> Callable[[Path], Any]:
    from prgflow.estimator import Estimator

    return lambda tmp: Estimator.from_pretrained(model.replace("{tmp}", str(tmp)), device=device)


def images_api(a: str, b: str, **kw) -> Callable[[Path], Any]:
    from prgflow.estimation_images import estimate_images

    return lambda tmp: estimate_images(str(tmp / a), str(tmp / b), **kw)


def _with(a: np.ndarray, index: tuple, value: float) -> np.ndarray:
    out = a.copy()
    out[index] = value
    return out


FLOAT = patch().astype(np.float32) / 255.0
U8 = patch()
BLUR = cv2.GaussianBlur(U8, (0, 0), 20)
RAMP = ramp(128)
UPSCALED = smooth_large(1024)[448:576, 448:576]


# --- the checks of the "ok" cases -------------------------------------------------------------------


def uint16_reads_as_uint8(tmp: Path) -> None:
    """uint16 = 257 x uint8 gives the same estimate and confidence on both paths (one rule)."""
    b = patch(seed=1)
    h8 = net().estimate(U8, b)
    h16 = net().estimate(U8.astype(np.uint16) * 257, b.astype(np.uint16) * 257)
    assert np.allclose(h8, h16, atol=1e-5), (h8, h16)
    c8 = net().estimate_with_confidence(U8, b, refine=False)
    c16 = net().estimate_with_confidence(U8.astype(np.uint16) * 257, b.astype(np.uint16) * 257, refine=False)
    assert np.allclose(c8[0], c16[0], atol=1e-5) and np.allclose(c8[1], c16[1], atol=1e-6), (c8, c16)


def known_warp(refine: bool) -> Callable[[Path], None]:
    """A pair synthesised with a known warp (as the frozen sets are) is recovered, with a confidence above 0.5."""

    def run(tmp: Path) -> None:
        from prgflow.data import build_source, synthesize_pair
        from prgflow.metrics import pair_errors

        truth = np.array([0.05, 0.06, -0.04])
        p1, p2 = synthesize_pair(build_source("embedded:test").load(0), truth, (40, 0))
        h, conf = net().estimate_with_confidence(p1, p2, refine=refine)
        es, et = pair_errors(h, truth[None])
        bound = 0.5 if refine else 4.0  # paper px: refined to sub-pixel; the network alone to a few px
        assert es[0] + et[0] < bound, (h, truth, es, et)
        assert conf[0] > 0.5, conf

    return run


def low_confidence(p: np.ndarray, refined_may_be_right: bool = False) -> Callable[[Path], None]:
    """Identical low-texture patches: the network's wrong estimate gets below 0.5, and so does the refined one.

    ``refined_may_be_right``: the patch keeps enough structure for Lucas-Kanade
    to find the true (identity) alignment at the score's peak; then the refined
    estimate must be right (below 0.1 paper px) or below 0.5.
    """

    def run(tmp: Path) -> None:
        from prgflow.metrics import pair_errors

        for refine in (False, True):
            h, conf = net().estimate_with_confidence(p, p, refine=refine)
            es, et = pair_errors(h, np.zeros((1, 3)))
            right = refine and refined_may_be_right and es[0] + et[0] < 0.1
            assert conf.shape == (1,) and (conf[0] < 0.5 or right), (refine, h, conf)
            if not refine:
                assert es[0] + et[0] > 2.0, ("the network was right: the case tests nothing", h)

    return run


def batched_shapes(tmp: Path) -> None:
    """Leading axes are kept by ``estimate`` and flattened by ``estimate_with_confidence``."""
    batch = np.stack([np.stack([U8, patch(seed=2)])] * 2)  # [2, 2, 128, 128]
    assert net().estimate(batch, batch).shape == (2, 2, 3)
    h, conf = net().estimate_with_confidence(batch, batch, refine=False)
    assert h.shape == (4, 3) and conf.shape == (4,)


def flat_is_uncertifiable(tmp: Path) -> None:
    from prgflow.refinement.confidence import certifiability, load_calibration

    cal = load_calibration()
    assert certifiability(np.full((128, 128), 7, np.uint8), U8, np.zeros(3), cal) == 0.0
    assert certifiability(U8, U8, np.zeros(3), cal) == 1.0  # textured, and at the score's peak


def _cuda_cases() -> list[Case]:
    out = []
    if not torch.cuda.is_available():
        out.append(Case("api-device-cuda-cpu-build", "api", load(NET, "cuda"), match=r"device 'cuda' is not available.*available: cpu"))
    mps = getattr(torch.backends, "mps", None)
    if not (mps is not None and mps.is_available()):
        out.append(Case("api-device-mps", "api", load(NET, "mps"), match=r"device 'mps' is not available"))
    return out


def load_none(tmp: Path) -> Any:
    from prgflow.estimator import Estimator

    return Estimator.from_pretrained(None)


CASES = [
    # the patch rule, on Estimator.estimate
    Case("api-empty-batch", "api", estimate(np.zeros((0, 128, 128), np.uint8)), match=r"p1 holds no patches"),
    Case("api-1d", "api", estimate(np.zeros(128, np.uint8)), match=r"p1 has shape \(128,\)"),
    Case("api-wrong-size", "api", estimate(np.zeros((64, 64), np.uint8)),
         match=r"p1 has shape \(64, 64\).*prgflow\.estimation_images\.estimate_images"),
    Case("api-2-channels", "api", estimate(np.zeros((128, 128, 2), np.uint8)), match=r"p1 has shape \(128, 128, 2\)"),
    Case("api-batch-mismatch", "api", estimate(np.stack([U8] * 2), np.stack([U8] * 3)), match=r"p1 \(2, 128, 128\) and p2 \(3, 128, 128\)"),
    Case("api-grey-vs-rgb", "api", estimate(U8, np.repeat(U8[..., None], 3, -1)), match=r"same shape"),
    Case("api-nan", "api", estimate(_with(FLOAT, (3, 3), np.nan)), match=r"p1 contains 1 NaN or infinite"),
    Case("api-inf-p2", "api", estimate(FLOAT, _with(FLOAT, (0, 0), -np.inf)), match=r"p2 contains 1 NaN or infinite"),
    Case("api-float-centred", "api", estimate(FLOAT - 0.5), match=r"p1 holds float values in \[-0\.4\d*, 0\.4\d*\], outside \[0, 1\]"),
    Case("api-float-0-255", "api", estimate(FLOAT * 255), match=r"outside \[0, 1\].*divide 0\.\.255 data by 255"),
    Case("api-int64", "api", estimate(U8.astype(np.int64)), match=r"p1 has dtype int64"),
    Case("api-bool", "api", estimate(U8 > 100), match=r"dtype bool"),
    Case("api-complex", "api", estimate(U8.astype(np.complex64)), match=r"dtype complex64"),
    Case("api-string", "api", estimate("a.png"), match=r"p1 must be a NumPy array.*got str"),
    Case("api-none", "api", estimate(None), match=r"p1 must be a NumPy array"),
    Case("api-ragged-list", "api", estimate([[1, 2], [3]]), match=r"p1 cannot be read as an array"),
    Case("api-object-array", "api", estimate(np.full((128, 128), None, dtype=object)), match=r"dtype object"),
    Case("api-batch-size-0", "api", estimate(U8, batch_size=0), match=r"batch_size must be a positive integer, got 0"),
    Case("api-batch-size-float", "api", estimate(U8, batch_size=2.5), match=r"batch_size must be a positive integer"),
    # the same rule on estimate_with_confidence (it used to refuse uint16 and accept what estimate refused)
    Case("api-conf-empty-batch", "api", with_conf(np.zeros((0, 128, 128, 3), np.uint8)), match=r"holds no patches"),
    Case("api-conf-float-centred", "api", with_conf(FLOAT - 0.5, refine=True), match=r"outside \[0, 1\]"),
    Case("api-conf-nan", "api", with_conf(_with(FLOAT, (1, 2), np.nan), refine=True), match=r"NaN"),
    Case("api-conf-mismatch", "api", with_conf(U8, np.stack([U8] * 2)), match=r"same shape"),
    Case("api-uint16-both-paths", "api", uint16_reads_as_uint8, expect="ok"),
    Case("api-batched-shapes", "api", batched_shapes, expect="ok"),
    # known truth, and no confidence without texture
    Case("api-known-warp-network", "api", known_warp(refine=False), expect="ok"),
    Case("api-known-warp-refined", "api", known_warp(refine=True), expect="ok"),
    Case("api-identical-ramp", "api", low_confidence(RAMP), expect="ok"),
    Case("api-identical-vertical-ramp", "api", low_confidence(np.ascontiguousarray(RAMP.T)), expect="ok"),
    Case("api-identical-blur", "api", low_confidence(BLUR, refined_may_be_right=True), expect="ok"),
    Case("api-identical-upscaled-frame", "api", low_confidence(UPSCALED), expect="ok"),
    Case("api-certifiability-flat", "api", flat_is_uncertifiable, expect="ok"),
    # devices and model folders
    Case("api-device-gpu0", "api", load(NET, "gpu0"), match=r"device 'gpu0' is not a device name; available here: cpu"),
    Case("api-device-cuda99", "api", load(NET, "cuda:99"), match=r"device 'cuda:99' is not available"),
    Case("api-device-number", "api", load(NET, 3.5), match=r"device 3\.5 is not a device name"),
    *_cuda_cases(),
    Case("api-model-none", "api", load_none, match=r"model must be a shipped model name or a path"),
    Case("api-config-list", "api", load(), lambda tmp: copy_model(tmp, config=[1, 2]), match=r"config\.json holds a JSON list"),
    Case("api-config-no-arch", "api", load(), lambda tmp: copy_model(tmp, config={"size": "small"}), match=r"lacks 'arch', 'warps'"),
    Case("api-config-bad-widths", "api", load(), lambda tmp: copy_model(tmp, config={"arch": "vanilla", "size": "small", "warps": "Tx1,Sx1",
                                                                                      "widths": {"depth": 3}}),
         match=r"config\.json of .*malformed field"),
    Case("api-last-no-weights", "api", load(), lambda tmp: copy_model(tmp, last=["step.safetensors"]), match=r"last\.json holds a JSON list"),
    Case("api-last-weights-missing", "api", load(), lambda tmp: copy_model(tmp, last={"weights": "gone.safetensors"}),
         match=r"weights file not found: .*gone\.safetensors"),
    Case("api-model-ok", "api", load(), lambda tmp: copy_model(tmp, last={"weights": "step.safetensors"}), expect="ok"),
    # estimate_images (the API behind `prgflow estimate`)
    Case("api-images-folder", "api", images_api("a", "b.png"), lambda tmp: (tmp / "a").mkdir(), match=r"image1 .*a: is a folder"),
    Case("api-images-nan-tiff", "api", images_api("a.tif", "b.png"), float_tiff(lambda img: img.__setitem__((2, 2), np.nan)),
         match=r"a\.tif: 1 pixel is NaN or infinite"),
    Case("api-images-bad-fit", "api", images_api("a.png", "a.png", fit="stretch"), images(textured), match=r"fit must be one of"),
    Case("api-images-bad-device", "api", images_api("a.png", "a.png", device="gpu0"), images(textured), match=r"device 'gpu0'"),
    # the classical baselines' estimate
    Case("api-baseline-nan", "api", baseline("fft", _with(FLOAT, (4, 4), np.nan)), match=r"P1 contains NaN or inf"),
    Case("api-baseline-float-centred", "api", baseline("fft", FLOAT - 0.5), match=r"P1 holds float values in \[-0\.4\d*, 0\.4\d*\]; give float patches in \[0, 1\]"),
    Case("api-baseline-size-mismatch", "api", baseline("orb", U8, patch(64)), match=r"must have the same size"),
    Case("api-baseline-too-small", "api", baseline("fft", np.zeros((8, 8), np.uint8)), match=r"8x8 px is too small"),
    Case("api-baseline-int64", "api", baseline("ecc", U8.astype(np.int64)), match=r"dtype int64"),
    Case("api-baseline-list", "api", baseline("fft", U8.tolist()), match=r"must be a NumPy array, got list"),
    Case("api-baseline-4d", "api", baseline("fft", np.zeros((2, 128, 128, 1), np.uint8)), match=r"got shape \(2, 128, 128, 1\)"),
    Case("api-baseline-unknown", "api", baseline("surfy", U8), match=r"surfy"),
]
