"""De-rotation with the infinite homography and the choice of the network's patch.

Convention:
    Pixels follow OpenCV / :mod:`prgflow.geometry.coords`: ``(x, y)``, centre of
    the top-left pixel at ``(0, 0)``, ``K`` maps camera coordinates (x right,
    y down, z along the optical axis) to pixels.  ``W_R_C = W_R_B @ B_R_C``.

    A pure rotation of the camera moves image points by the *infinite
    homography* (Hartley & Zisserman, 2nd ed., Sec. 13.4, eq. 13.7)::

        x' = K  C1_R_C0  K^-1 x           C1_R_C0 = (W_R_C1)^T W_R_C0

    which renders frame 0 as if it had been taken with the orientation of
    frame 1 (same position).  After it, frames 0 and 1 differ by the camera's
    translation only, which the network's pseudo-similarity models.

The patch (a documented choice): the network sees a ``side x side`` patch
centred on the principal point, cut from the frame downscaled by
``downscale`` (default: the centre 256 x 256 of the 640 x 480 frame, halved
by a Gaussian pyramid level).  Its label units are those of the 300 px
training crop, so a label shift ``t`` is ``150 * t`` patch pixels, i.e.
``150 * downscale * t`` frame pixels.  At 90 Hz, a prediction every 4 frames,
0.5 m/s and ~1.5 m above the floor the shift is ~0.1 label units with
``downscale=2``, inside the training range ``gamma1 = 0.2``; with the raw
centre 128 x 128 (``downscale=1``) it would be twice that and leave it at
~1 m/s.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from prgflow.errors import InputError

LABEL_PX = 150.0  # patch pixels per crop-normalised label unit (300 px crop / 2), docs/protocol.md


@dataclass(frozen=True)
class PatchGeometry:
    """Which part of the frame the estimator sees: ``side`` px, pyramid ``downscale`` (1, 2, 4, ...)."""

    side: int = 128
    downscale: int = 2

    def __post_init__(self) -> None:
        if self.downscale < 1 or self.downscale & (self.downscale - 1):
            raise InputError(f"patch downscale must be a power of two (1, 2, 4, ...), got {self.downscale}")
        if self.side < 8:
            raise InputError(f"patch side must be at least 8 px, got {self.side}")

    @property
    def levels(self) -> int:
        return int(np.log2(self.downscale))


@dataclass
class PatchPair:
    """Two patches cut for one frame pair (frame i0 de-rotated into i1), with the maps back to each frame."""

    p1: np.ndarray  # [side, side] uint8: frame i0, de-rotated into frame i1's orientation
    p2: np.ndarray  # [side, side] uint8: frame i1
    i0: int
    i1: int
    frame0_from_patch1: np.ndarray  # [3, 3] patch-1 px -> frame-i0 px
    frame1_from_patch2: np.ndarray  # [3, 3] patch-2 px -> frame-i1 px
    geometry: PatchGeometry


def camera_rotation(W_R_B: np.ndarray, B_T_C: np.ndarray) -> np.ndarray:
    """``W_R_C`` for ``[..., 3, 3]`` body attitudes and the ``[4, 4]`` camera mount."""
    return np.asarray(W_R_B, float) @ np.asarray(B_T_C, float)[:3, :3]


def infinite_homography(K: np.ndarray, C1_R_C0: np.ndarray) -> np.ndarray:
    """Pixel map frame-0 -> frame-0-in-orientation-1: ``K C1_R_C0 K^-1`` (H&Z eq. 13.7)."""
    K = np.asarray(K, float)
    return K @ np.asarray(C1_R_C0, float) @ np.linalg.inv(K)


def relative_rotation(W_R_C0: np.ndarray, W_R_C1: np.ndarray) -> np.ndarray:
    """``C1_R_C0``: rotates frame-0 camera coordinates into frame-1's."""
    return np.swapaxes(W_R_C1, -1, -2) @ W_R_C0


def frame_from_patch(K: np.ndarray, geom: PatchGeometry) -> np.ndarray:
    """3x3 map patch pixel -> full-resolution frame pixel (the patch is centred on the principal point)."""
    c = (geom.side - 1) / 2
    d = geom.downscale
    return np.array([[d, 0.0, K[0, 2] - d * c], [0.0, d, K[1, 2] - d * c], [0.0, 0.0, 1.0]])


def level_from_frame(levels: int) -> np.ndarray:
    """3x3 map full-resolution pixel -> pixel of pyramid level ``levels`` (``cv2.pyrDown`` halves, centres at 2i + 0.5)."""
    d = 2.0**levels
    return np.array([[1 / d, 0.0, 0.5 / d - 0.5], [0.0, 1 / d, 0.5 / d - 0.5], [0.0, 0.0, 1.0]])


def pyramid(frame: np.ndarray, levels: int) -> np.ndarray:
    """Downscale a grey frame by ``2**levels`` with Gaussian pyramid steps (anti-aliased)."""
    img = np.asarray(frame)
    if img.ndim != 2:
        raise InputError(f"frames must be grey [H, W], got shape {img.shape}")
    for _ in range(levels):
        img = cv2.pyrDown(img)
    return img


def extract_patch(level_img: np.ndarray, frame_from_patch_px: np.ndarray, geom: PatchGeometry) -> np.ndarray:
    """Sample a ``side x side`` patch: patch pixel ``p`` takes the frame pixel ``frame_from_patch_px @ p``.

    ``level_img`` is the frame at pyramid level ``geom.levels`` (:func:`pyramid`);
    bilinear, borders replicated (de-rotation of a few degrees pulls in at most
    a few pixels from outside the 256 px centre, never outside the frame).
    """
    M = level_from_frame(geom.levels) @ frame_from_patch_px
    return cv2.warpPerspective(
        level_img, M, (geom.side, geom.side), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_REPLICATE
    )


def derotated_patch_maps(K: np.ndarray, C1_R_C0: np.ndarray, geom: PatchGeometry) -> tuple[np.ndarray, np.ndarray]:
    """``(frame0_from_patch1, frame1_from_patch2)``: where P1 (frame 0, de-rotated into
    frame 1's orientation) and P2 (frame 1, as is) sample their frames."""
    A = frame_from_patch(K, geom)
    return np.linalg.inv(infinite_homography(K, C1_R_C0)) @ A, A
