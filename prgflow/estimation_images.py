"""Two image files -> one estimate (what ``prgflow estimate`` does).

What is accepted (checked where the files are read, before the model loads):
    files      any format OpenCV decodes (PNG, JPEG, TIFF, BMP, WebP, PGM/PPM ...);
               the first page of a multi-page TIFF.  A folder, a missing,
               unreadable, empty (0 bytes) or undecodable file is refused.
    samples    8-bit (as is), 16-bit (``v / 257``, so 65535 -> 255) or float
               32/64-bit with every value finite and in [0, 1] (``v * 255``);
               float images with NaN / inf or values outside [0, 1], signed or
               32-bit integer images are refused (no silent clipping).
    channels   grey, grey + alpha, BGR or BGRA as stored (alpha is ignored);
               read as RGB, then the network's own input (grey luma or RGB).
    size       both images the same size; ``--fit crop`` needs at least 128 px
               on each side, ``--fit resize`` at least 32 px.

What is done to images of other sizes (documented choice):
    ``crop``   the centre 128 x 128 patch of each image (pixels unchanged, so
               the shift in pixels is ``150 t``); images must be >= 128 px.
    ``resize`` the centre ``L x L`` square (``L`` = short side) resized to
               128 x 128 (shift in original pixels is ``150 t L / 128``).
"""

from __future__ import annotations

import os

import cv2
import numpy as np

from prgflow.data.pairs import PATCH_SIZE
from prgflow.errors import DataError, InputError
from prgflow.estimators.registry import DEFAULT_ESTIMATOR, DEFAULT_NETWORK
from prgflow.metrics import to_pixels

FIT_MODES = ("crop", "resize")
MIN_RESIZE_SIDE = 32
ACCEPTED = "8- or 16-bit integer, or float in [0, 1]"


def check_image_path(path: str, what: str) -> None:
    """Refuse, by name, a path that cannot be an image file (before anything is decoded)."""
    if not isinstance(path, (str, os.PathLike)) or not os.fspath(path):
        raise InputError(f"{what}: empty path; give an image file")
    path = os.fspath(path)
    if os.path.isdir(path):
        raise InputError(f"{what} {path}: is a folder, not an image file; give an image file")
    if not os.path.exists(path):
        raise DataError(f"{what} {path}: image file not found")
    if not os.path.isfile(path):
        raise InputError(f"{what} {path}: is not a regular file; give an image file")
    if not os.access(path, os.R_OK):
        raise DataError(f"{what} {path}: cannot be read (permission denied)")
    if os.path.getsize(path) == 0:
        raise DataError(f"{what} {path}: is empty (0 bytes), not an image")


def read_image(path: str, what: str = "image") -> np.ndarray:
    """Read an image file as ``H x W x 3`` uint8 RGB by the rules above; :class:`DataError` / :class:`InputError` naming it."""
    check_image_path(path, what)
    try:
        data = np.fromfile(path, dtype=np.uint8)
    except OSError as err:
        raise DataError(f"{what} {path}: cannot be read ({err.strerror or err})") from None
    img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED)
    if img is None:
        raise DataError(f"{what} {path}: not an image OpenCV can decode (corrupt, truncated or another kind of file)")
    return _channels_to_rgb(_to_uint8(img, path, what), path, what)


def _channels_to_rgb(img: np.ndarray, path: str, what: str) -> np.ndarray:
    """Grey / grey+alpha / BGR / BGRA (OpenCV's order) -> RGB with the original sample type."""
    if img.ndim == 2:
        return np.repeat(img[..., None], 3, axis=-1)
    if img.ndim == 3 and img.shape[-1] in (1, 2):
        return np.repeat(img[..., :1], 3, axis=-1)
    if img.ndim == 3 and img.shape[-1] in (3, 4):
        return np.ascontiguousarray(img[..., 2::-1])  # BGR(A) -> RGB, alpha dropped
    raise DataError(f"{what} {path}: cannot use an image of shape {img.shape}; give a grey, RGB or RGBA image")


def _to_uint8(img: np.ndarray, path: str, what: str) -> np.ndarray:
    """The sample rule of the module docstring, on the image as decoded (any channels) -> uint8."""
    if img.dtype == np.uint8:
        return np.ascontiguousarray(img)
    if img.dtype == np.uint16:
        return np.round(img / 257.0).astype(np.uint8)
    if img.dtype.kind == "f":
        bad = (~np.isfinite(img)).reshape(img.shape[0], img.shape[1], -1).any(axis=-1)  # per pixel, any channel
        if bad.any():
            n = int(bad.sum())
            raise InputError(f"{what} {path}: {n} pixel{' is' if n == 1 else 's are'} NaN or infinite; "
                             f"give an image of finite values ({ACCEPTED})")
        lo, hi = float(img.min()), float(img.max())
        if lo < 0.0 or hi > 1.0:
            raise InputError(f"{what} {path}: float values span [{lo:.4g}, {hi:.4g}], outside [0, 1]; "
                             "save float images scaled to [0, 1], or as 8- or 16-bit integers")
        return np.round(img * 255.0).astype(np.uint8)
    raise InputError(f"{what} {path}: {img.dtype} samples are not supported; give an image of {ACCEPTED} samples")


def centre_patch(img: np.ndarray, fit: str) -> tuple[np.ndarray, float]:
    """-> (128 x 128 x 3 patch, input pixels per patch pixel)."""
    h, w = img.shape[:2]
    if fit == "crop":
        if h < PATCH_SIZE or w < PATCH_SIZE:
            raise InputError(f"image is {w}x{h} px; --fit crop needs at least 128 x 128 px (try --fit resize)")
        y0, x0 = (h - PATCH_SIZE) // 2, (w - PATCH_SIZE) // 2
        return img[y0 : y0 + PATCH_SIZE, x0 : x0 + PATCH_SIZE], 1.0
    if fit == "resize":
        side = min(h, w)
        if side < MIN_RESIZE_SIDE:
            raise InputError(f"image is {w}x{h} px, too small to estimate motion (--fit resize needs >= 32 px on each side)")
        y0, x0 = (h - side) // 2, (w - side) // 2
        sq = img[y0 : y0 + side, x0 : x0 + side]
        interp = cv2.INTER_AREA if side > PATCH_SIZE else cv2.INTER_CUBIC
        return cv2.resize(sq, (PATCH_SIZE, PATCH_SIZE), interpolation=interp), side / PATCH_SIZE
    raise InputError(f"fit must be one of {FIT_MODES}, not {fit!r}")


def _on_device(name: str) -> str:
    """The estimator that ``device`` can run: a shipped graph (``NAME@ort-fp32``) becomes the PyTorch network
    of the same weights (``NAME``); another runtime cannot take a device."""
    from prgflow.shipped import GRAPH_RUNTIME

    refined = name.endswith("+lk")
    inner = name.removesuffix("+lk")
    net, sep, runtime = inner.rpartition("@")
    if not sep:
        return name
    if runtime != GRAPH_RUNTIME:
        raise InputError(f"a device applies to PyTorch networks; {inner} runs under {runtime} on the CPU "
                         "(give --model NAME, a shipped name, for the PyTorch network)")
    return net + ("+lk" if refined else "")


def estimate_images(
    path1: str, path2: str, model: str | None = None, fit: str = "crop", device=None, refine: bool = True,
    presmooth: bool = True,
) -> dict:
    """Estimate ``s, tx, ty`` from image file ``path1`` to ``path2`` (files as the module docstring accepts).

    ``model``: any estimator name of :func:`prgflow.estimators.create_estimator` (a shipped network
    ``NAME@ort-fp32`` from its ONNX graph, ``NAME`` for the PyTorch network, a cascade, a run folder, a classical
    baseline); ``None`` = the default estimator (:data:`~prgflow.estimators.registry.DEFAULT_ESTIMATOR`), or with
    ``refine=False`` the default network alone (the cascade
    :data:`~prgflow.estimators.registry.DEFAULT_NETWORK`); ``refine`` adds ``+lk`` to a named model; ``presmooth`` lets a network blur a noisy pair first
    (:mod:`prgflow.estimators.presmooth`).  ``device`` (other than the CPU) runs the PyTorch network: the default's
    shipped graph is replaced by the PyTorch network of the same weights.
    Convention: content of image 1 at normalised ``x`` appears in image 2 at
    ``H x`` (:mod:`prgflow.estimator`); ``tx_px, ty_px`` are in pixels of the
    input images (right, down).  Everything is checked before the model loads.
    """
    from prgflow.estimators import create_estimator
    from prgflow.estimators.refined import confidence_of_estimate

    if fit not in FIT_MODES:
        raise InputError(f"fit must be one of {FIT_MODES}, not {fit!r}")
    if model is None:
        model = DEFAULT_ESTIMATOR if refine else DEFAULT_NETWORK
    if not isinstance(model, str) or not model.strip():
        raise InputError(f"model must be an estimator name, got {model!r}")
    name = model.strip()
    if refine and not name.endswith("+lk"):
        name += "+lk"
    if device is not None and str(device).strip().lower() not in ("", "auto", "cpu"):
        name = _on_device(name)
        from prgflow.estimator import resolve_device

        resolve_device(device)  # checked before any image is read
    check_image_path(path1, "image1")
    check_image_path(path2, "image2")
    img1, img2 = read_image(path1, "image1"), read_image(path2, "image2")
    if img1.shape != img2.shape:
        raise InputError(f"{path1} is {img1.shape[1]}x{img1.shape[0]} but {path2} is {img2.shape[1]}x{img2.shape[0]}; "
                         "give two images of the same size")
    p1, scale = centre_patch(img1, fit)
    p2, _ = centre_patch(img2, fit)
    est = create_estimator(name, device=device, presmooth=bool(presmooth))
    if est.card.kind == "refined":
        hs, conf = est.estimate_with_score(p1, p2)
    else:
        hs = est.estimate(p1, p2)
        conf = confidence_of_estimate(hs, p1, p2)
    h = hs[0]
    px = to_pixels(h, scale)
    return {
        "model": est.name, "presmooth": est.card.presmooth, "fit": fit, "confidence": float(conf[0]), "patch_source_px": int(round(PATCH_SIZE * scale)),
        "s": float(h[0]), "tx": float(h[1]), "ty": float(h[2]),
        "tx_px": float(px[1]), "ty_px": float(px[2]),
        "convention": "content of image1 at x appears in image2 at H x; H = [[1+s,0,tx],[0,1+s,ty],[0,0,1]] in coordinates normalised to a 300 px crop (1 unit = 150 px)",
    }
