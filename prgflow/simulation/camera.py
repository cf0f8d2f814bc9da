"""A down-facing global-shutter pinhole camera rendering the textured ground plane.

For the plane ``Z = 0`` a world point ``(X, Y, 0)`` projects as
``x ~ K [r1 r2 t] (X, Y, 1)^T`` (Hartley & Zisserman, 2nd ed., eq. 8.1 with
``Z = 0``), where ``[R | t] = C_T_W``.  Composed with the texture placement
``world_from_texture`` this is one homography ``image_from_texture``, so a frame
is one ``cv2.warpPerspective`` of the texture-pyramid level whose pixels are
about as large as the camera's footprint pixels (no aliasing, few ms per frame).

Defaults follow the paper's camera (Sec. VI-A): 640 x 480 px at 90 Hz, 16 mm
lens, about 22 deg diagonal field of view, so
``f = (diagonal / 2) / tan(22 deg / 2) = 400 / 0.1944 = 2058 px``.

Convention:
    camera ``C``: OpenCV, x right, y down, z along the optical axis; pixel
    ``(u, v)`` integer = pixel centre, ``cx = (W - 1) / 2``.  Poses are
    ``W_T_C`` (camera -> world, 4x4).  ``DOWNWARD_B_T_C`` mounts the camera
    looking along body -z with image "up" (-y_C) pointing body forward (+x_B):
    ``x_C = -y_B``, ``y_C = -x_B``, ``z_C = -z_B``.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from prgflow.errors import ConfigError, InputError
from prgflow.simulation.texture import GroundTexture

DOWNWARD_B_T_C = np.array(
    [
        [0.0, -1.0, 0.0, 0.0],
        [-1.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, -1.0, -0.05],  # lens 5 cm below the body origin
        [0.0, 0.0, 0.0, 1.0],
    ]
)


def intrinsics_from_fov(width: int, height: int, diag_fov_deg: float) -> np.ndarray:
    """Pinhole ``K`` (square pixels, centred principal point) for a diagonal field of view."""
    if not 0 < diag_fov_deg < 180:
        raise InputError(f"diagonal field of view must lie in (0, 180) degrees, got {diag_fov_deg}")
    f = 0.5 * np.hypot(width, height) / np.tan(np.deg2rad(diag_fov_deg) / 2)
    return np.array([[f, 0.0, (width - 1) / 2], [0.0, f, (height - 1) / 2], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class CameraModel:
    width: int = 640
    height: int = 480
    rate_hz: float = 90.0
    diag_fov_deg: float = 22.0
    lens_mm: float = 16.0  # documentation only: f in px follows from the field of view

    def __post_init__(self) -> None:
        if self.width < 16 or self.height < 16 or self.rate_hz <= 0:
            raise ConfigError(f"camera {self.width}x{self.height} px at {self.rate_hz} Hz makes no sense")

    @property
    def K(self) -> np.ndarray:
        return intrinsics_from_fov(self.width, self.height, self.diag_fov_deg)


@dataclass(frozen=True)
class CameraNoise:
    """Optional image degradations (``camera_noise=True`` in ``simulate_flight``)."""

    read_noise_grey: float = 3.0  # Gaussian read noise sigma, grey levels of 255
    shot_noise_gain: float = 0.05  # Poisson-like: variance += gain * signal (grey levels)
    defocus_sigma_px: float = 0.8  # Gaussian blur
    exposure_s: float = 0.004  # motion blur: the frame integrates the pose over this time
    motion_blur_samples: int = 3
    exposure_swing: float = 0.15  # relative gain change (slow sinusoid + per-frame jitter/3)


def image_from_texture(K: np.ndarray, W_T_C: np.ndarray, world_from_tex: np.ndarray) -> np.ndarray:
    """Homography mapping texture pixels to image pixels for the ground plane (module docstring)."""
    C_T_W = np.linalg.inv(W_T_C)
    plane = C_T_W[:3, [0, 1, 3]]  # [r1 r2 t]: Z = 0 drops the third column
    return K @ plane @ world_from_tex


def ground_footprint(K: np.ndarray, W_T_C: np.ndarray, width: int, height: int) -> np.ndarray:
    """World ``(X, Y)`` of the four image corners on ``Z = 0`` ``[4, 2]``; InputError if a corner sees the sky."""
    corners = np.array([[-0.5, -0.5, 1.0], [width - 0.5, -0.5, 1.0], [width - 0.5, height - 0.5, 1.0], [-0.5, height - 0.5, 1.0]])
    rays_w = (W_T_C[:3, :3] @ np.linalg.solve(K, corners.T)).T  # [4, 3]
    if np.any(rays_w[:, 2] >= -1e-9):
        raise InputError("a camera ray points above the horizon: the camera must look at the ground")
    centre = W_T_C[:3, 3]
    lam = -centre[2] / rays_w[:, 2]
    return centre[:2] + lam[:, None] * rays_w[:, :2]


def choose_level(H_img_tex0: np.ndarray, width: int, height: int, n_levels: int) -> int:
    """Pyramid level whose texels are no smaller than the image pixels at the image centre."""
    # Jacobian of texture -> image at the image centre (through the inverse map)
    H_inv = np.linalg.inv(H_img_tex0)
    c = np.array([(width - 1) / 2, (height - 1) / 2, 1.0])
    p = H_inv @ c
    J = (H_inv[:2, :2] * p[2] - np.outer(p[:2], H_inv[2, :2])) / p[2] ** 2  # d(tex)/d(img)
    texels_per_pixel = np.sqrt(abs(np.linalg.det(J)))
    return int(np.clip(np.floor(np.log2(max(texels_per_pixel, 1e-9))), 0, n_levels - 1))


def render_view(texture: GroundTexture, K: np.ndarray, W_T_C: np.ndarray, width: int, height: int) -> np.ndarray:
    """Ideal float32 grey frame of the ground seen from ``W_T_C`` (no noise)."""
    H0 = image_from_texture(K, W_T_C, texture.world_from_texture)
    level = choose_level(H0, width, height, len(texture.levels))
    H = image_from_texture(K, W_T_C, texture.world_from_level(level))
    out = cv2.warpPerspective(
        texture.levels[level], H, (width, height), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0
    )
    return out.astype(np.float32)


def degrade(img: np.ndarray, noise: CameraNoise, gain: float, rng: np.random.Generator) -> np.ndarray:
    """Exposure gain, defocus, shot and read noise on a float frame -> uint8."""
    out = img * gain
    if noise.defocus_sigma_px > 0:
        out = cv2.GaussianBlur(out, (0, 0), noise.defocus_sigma_px)
    var = noise.read_noise_grey**2 + noise.shot_noise_gain * np.maximum(out, 0)
    out = out + rng.standard_normal(out.shape, dtype=np.float32) * np.sqrt(var).astype(np.float32)
    return np.clip(out + 0.5, 0, 255).astype(np.uint8)
