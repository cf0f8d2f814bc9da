"""The one patch validator of the package: shapes, dtypes, value ranges, grey / RGB.

Every pair estimator (:mod:`prgflow.estimators`) and the public
:class:`prgflow.estimator.Estimator` read their patches through
:func:`as_patch_batch`, so one rule (``PATCH_RULE``) says what a patch is.
"""

from __future__ import annotations

import numpy as np

from prgflow.data.pairs import PATCH_SIZE
from prgflow.errors import InputError

PATCH_RULE = (
    "patches are [..., 128, 128] (grey) or [..., 128, 128, 1|3] (grey / RGB) NumPy arrays of uint8 (0..255), "
    "uint16 (0..65535) or float (0..1)"
)


def patch_values(a: np.ndarray, what: str) -> np.ndarray:
    """The one value rule: uint8 / 255, uint16 / 65535, float as is but only inside [0, 1]; -> float32."""
    if a.dtype == np.uint8:
        return a.astype(np.float32) / 255.0
    if a.dtype == np.uint16:
        return a.astype(np.float32) / 65535.0
    if a.dtype.kind != "f":
        raise InputError(f"{what} has dtype {a.dtype}; {PATCH_RULE} (convert with .astype(np.uint8) for 0..255 data)")
    finite = np.isfinite(a)
    if not finite.all():
        raise InputError(f"{what} contains {int((~finite).sum())} NaN or infinite values; give finite values in [0, 1]")
    lo, hi = float(a.min()), float(a.max())
    if lo < -1e-6 or hi > 1.0 + 1e-6:
        raise InputError(
            f"{what} holds float values in [{lo:.4g}, {hi:.4g}], outside [0, 1]; float patches must lie in [0, 1] "
            "(divide 0..255 data by 255, or pass uint8; shift zero-centred data by +0.5)"
        )
    return np.clip(a, 0.0, 1.0).astype(np.float32)


def as_patch_batch(p: np.ndarray, what: str) -> np.ndarray:
    """Validate patches by the one rule of this API and return them as float32 in [0, 1], channels last.

    Accepted (``PATCH_RULE``): ``[..., 128, 128]`` (grey) or
    ``[..., 128, 128, C]`` with ``C`` in (1, 3) (grey / RGB), any number of
    leading batch axes (at least one patch); dtype uint8 (0..255, divided by
    255), uint16 (0..65535, divided by 65535) or float (values in [0, 1],
    finite).  Anything else (other integer types, bool, complex, objects,
    float outside [0, 1], NaN / inf, an empty batch) is an :class:`InputError`
    naming ``what``.  Returns ``[..., 128, 128, C]``.
    """
    if isinstance(p, (str, bytes)) or p is None:
        raise InputError(f"{what} must be a NumPy array of patches, got {type(p).__name__}; {PATCH_RULE}")
    try:
        a = np.asarray(p)
    except (ValueError, TypeError) as err:  # ragged lists
        raise InputError(f"{what} cannot be read as an array ({err}); {PATCH_RULE}") from None
    if a.ndim >= 2 and a.shape[-2:] == (PATCH_SIZE, PATCH_SIZE):
        a = a[..., None]
    if a.ndim < 3 or a.shape[-3:-1] != (PATCH_SIZE, PATCH_SIZE) or a.shape[-1] not in (1, 3):
        raise InputError(
            f"{what} has shape {a.shape}; {PATCH_RULE}. For image files of any size use "
            "prgflow.estimation_images.estimate_images (or `prgflow estimate`), which cuts the patches"
        )
    if a.size == 0:
        raise InputError(f"{what} holds no patches (shape {a.shape}); give at least one 128 x 128 patch")
    return patch_values(a, what)


def check_pair(p1: np.ndarray, p2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Both patch arguments through :func:`as_patch_batch`, with the same batch shape and channel count."""
    a, b = as_patch_batch(p1, "p1"), as_patch_batch(p2, "p2")
    if a.shape != b.shape:
        raise InputError(
            f"p1 {np.shape(p1)} and p2 {np.shape(p2)} must have the same shape (same batch, same channels); "
            "p1[k] is paired with p2[k]"
        )
    return a, b


def flat_pair(p1: np.ndarray, p2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`check_pair`, then flattened to ``[N, 128, 128, C]`` float32 in [0, 1]."""
    a, b = check_pair(p1, p2)
    return a.reshape(-1, *a.shape[-3:]), b.reshape(-1, *b.shape[-3:])


def grey_uint8(x: np.ndarray) -> np.ndarray:
    """``[N, 128, 128, C]`` float in [0, 1] -> ``[N, 128, 128]`` uint8 grey (ITU-R 601 luma for RGB, as OpenCV).

    uint8 input that went through :func:`as_patch_batch` comes back exactly.
    """
    from prgflow.baselines.base import as_grey_patch

    u8 = np.round(x * 255.0).astype(np.uint8)
    return np.stack([as_grey_patch(p) for p in u8])


def match_channels(x: np.ndarray, grey: bool) -> np.ndarray:
    """``[..., C]`` float patches -> the channels a network takes: luma (ITU-R 601, as in training) or RGB."""
    if grey and x.shape[-1] == 3:
        return (x @ np.array([0.299, 0.587, 0.114], np.float32))[..., None]
    if not grey and x.shape[-1] == 1:
        return np.repeat(x, 3, axis=-1)
    return x
