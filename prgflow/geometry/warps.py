"""Warp families as data: vector <-> 3x3 matrix, identity, compose, inverse.

Convention (the one place it is written down; everything else refers here):
    A warp ``H`` acts on homogeneous *normalised* coordinates ``x = [u, v, 1]``
    (see :mod:`prgflow.geometry.coords`) and maps a point of the first image to
    where the same scene point appears in the second image::

        x2 = H @ x1            (paper Eq. 1: x_{t+1} = H_t^{t+1} x_t)

    so the second image is ``I2(x) = I1(H^-1 x)``: to render ``I2`` every output
    pixel ``x`` *samples* ``I1`` at ``H^-1 x``.  Consequently ``tx > 0`` moves
    image content towards +u (to the right), ``ty > 0`` moves it down
    (+v, rows grow downwards) and ``s > 0`` zooms in (content grows).

    Increments compose on the left: a block that predicts ``dH`` on top of the
    current estimate ``H`` gives ``H_new = dH @ H`` (normalised by ``H[2, 2]``).

Families (vector layouts):
    ``translation``        [tx, ty]
    ``scale``              [s]                     (isotropic zoom 1 + s)
    ``pseudo_similarity``  [s, tx, ty]             (the paper's h)
    ``similarity``         [s, tx, ty, yaw]        (yaw in radians, +u -> +v)
    ``homography``         [h00-1, h01, h02, h10, h11-1, h12, h20, h21]

All functions take torch tensors of shape ``[..., n]`` / ``[..., 3, 3]``; NumPy
arrays are accepted too and come back as NumPy (float64).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import torch

from prgflow.errors import InputError
from prgflow.registry import Registry

Array = torch.Tensor | np.ndarray


def _as_torch(x: Array) -> tuple[torch.Tensor, bool]:
    if isinstance(x, np.ndarray):
        return torch.from_numpy(np.asarray(x, dtype=np.float64)), True
    if not isinstance(x, torch.Tensor):
        return torch.as_tensor(np.asarray(x, dtype=np.float64)), True
    return x, False


def _back(x: torch.Tensor, was_numpy: bool) -> Array:
    return x.numpy() if was_numpy else x


def _eye_like(ref: torch.Tensor, batch_shape: tuple[int, ...]) -> torch.Tensor:
    eye = torch.eye(3, dtype=ref.dtype, device=ref.device)
    return eye.expand(*batch_shape, 3, 3).clone()


def normalise_matrix(mat: torch.Tensor) -> torch.Tensor:
    """Divide a homography by its ``[2, 2]`` entry (projective scale)."""
    return mat / mat[..., 2:3, 2:3]


# --- vector -> matrix ---------------------------------------------------------


def _translation_to_matrix(v: torch.Tensor) -> torch.Tensor:
    m = _eye_like(v, v.shape[:-1])
    m[..., 0, 2] = v[..., 0]
    m[..., 1, 2] = v[..., 1]
    return m


def _scale_to_matrix(v: torch.Tensor) -> torch.Tensor:
    m = _eye_like(v, v.shape[:-1])
    m[..., 0, 0] = 1 + v[..., 0]
    m[..., 1, 1] = 1 + v[..., 0]
    return m


def _pseudo_similarity_to_matrix(v: torch.Tensor) -> torch.Tensor:
    m = _eye_like(v, v.shape[:-1])
    m[..., 0, 0] = 1 + v[..., 0]
    m[..., 1, 1] = 1 + v[..., 0]
    m[..., 0, 2] = v[..., 1]
    m[..., 1, 2] = v[..., 2]
    return m


def _similarity_to_matrix(v: torch.Tensor) -> torch.Tensor:
    m = _eye_like(v, v.shape[:-1])
    c = (1 + v[..., 0]) * torch.cos(v[..., 3])
    s = (1 + v[..., 0]) * torch.sin(v[..., 3])
    m[..., 0, 0] = c
    m[..., 0, 1] = -s
    m[..., 1, 0] = s
    m[..., 1, 1] = c
    m[..., 0, 2] = v[..., 1]
    m[..., 1, 2] = v[..., 2]
    return m


def _homography_to_matrix(v: torch.Tensor) -> torch.Tensor:
    ones = torch.ones_like(v[..., :1])
    flat = torch.cat([v, torch.zeros_like(ones)], dim=-1) + torch.tensor(
        [1, 0, 0, 0, 1, 0, 0, 0, 0], dtype=v.dtype, device=v.device
    )
    flat[..., 8] = 1
    return flat.reshape(*v.shape[:-1], 3, 3)


# --- matrix -> vector (least-squares projection where not closed) --------------


def _matrix_to_translation(m: torch.Tensor) -> torch.Tensor:
    m = normalise_matrix(m)
    return torch.stack([m[..., 0, 2], m[..., 1, 2]], dim=-1)


def _ls_zoom(m: torch.Tensor) -> torch.Tensor:
    # argmin_z ||A - z I||_F over the 2x2 linear part A  ->  z = trace(A) / 2
    return 0.5 * (m[..., 0, 0] + m[..., 1, 1])


def _matrix_to_scale(m: torch.Tensor) -> torch.Tensor:
    m = normalise_matrix(m)
    return (_ls_zoom(m) - 1).unsqueeze(-1)


def _matrix_to_pseudo_similarity(m: torch.Tensor) -> torch.Tensor:
    m = normalise_matrix(m)
    return torch.stack([_ls_zoom(m) - 1, m[..., 0, 2], m[..., 1, 2]], dim=-1)


def _matrix_to_similarity(m: torch.Tensor) -> torch.Tensor:
    m = normalise_matrix(m)
    # argmin_{a,b} ||A - [[a,-b],[b,a]]||_F  ->  a = (A00+A11)/2, b = (A10-A01)/2
    a = 0.5 * (m[..., 0, 0] + m[..., 1, 1])
    b = 0.5 * (m[..., 1, 0] - m[..., 0, 1])
    zoom = torch.sqrt(a * a + b * b)
    yaw = torch.atan2(b, a)
    return torch.stack([zoom - 1, m[..., 0, 2], m[..., 1, 2], yaw], dim=-1)


def _matrix_to_homography(m: torch.Tensor) -> torch.Tensor:
    m = normalise_matrix(m)
    flat = m.reshape(*m.shape[:-2], 9)[..., :8]
    return flat - torch.tensor([1, 0, 0, 0, 1, 0, 0, 0], dtype=m.dtype, device=m.device)


@dataclass(frozen=True)
class WarpFamily:
    """One family of warps: its parameter count and vector<->matrix maps.

    ``to_vector`` is exact on members of the family and otherwise the
    least-squares projection of the (``[2,2]``-normalised) matrix's affine part
    onto the family, ignoring perspective terms (documented per family above).
    """

    name: str
    n_params: int
    names: tuple[str, ...]
    _to_matrix: Callable[[torch.Tensor], torch.Tensor]
    _to_vector: Callable[[torch.Tensor], torch.Tensor]

    def to_matrix(self, vec: Array) -> Array:
        v, was_np = _as_torch(vec)
        if v.shape[-1] != self.n_params:
            raise InputError(
                f"{self.name} warp needs {self.n_params} parameters {self.names}, got shape {tuple(v.shape)}"
            )
        return _back(self._to_matrix(v), was_np)

    def to_vector(self, mat: Array) -> Array:
        m, was_np = _as_torch(mat)
        if tuple(m.shape[-2:]) != (3, 3):
            raise InputError(f"expected [..., 3, 3] warp matrices, got shape {tuple(m.shape)}")
        return _back(self._to_vector(m), was_np)

    def identity(self, *batch: int, dtype: torch.dtype = torch.float32) -> torch.Tensor:
        return torch.zeros(*batch, self.n_params, dtype=dtype)

    def compose(self, outer: Array, inner: Array) -> Array:
        """Vector of ``M(outer) @ M(inner)``: apply ``inner`` first, then ``outer``."""
        a, was_np = _as_torch(outer)
        b, _ = _as_torch(inner)
        return _back(self._to_vector(self._to_matrix(a) @ self._to_matrix(b)), was_np)

    def inverse(self, vec: Array) -> Array:
        v, was_np = _as_torch(vec)
        return _back(self._to_vector(torch.linalg.inv(self._to_matrix(v))), was_np)


WARPS: Registry[WarpFamily] = Registry("warp family")
for _fam in (
    WarpFamily("translation", 2, ("tx", "ty"), _translation_to_matrix, _matrix_to_translation),
    WarpFamily("scale", 1, ("s",), _scale_to_matrix, _matrix_to_scale),
    WarpFamily(
        "pseudo_similarity", 3, ("s", "tx", "ty"), _pseudo_similarity_to_matrix, _matrix_to_pseudo_similarity
    ),
    WarpFamily("similarity", 4, ("s", "tx", "ty", "yaw"), _similarity_to_matrix, _matrix_to_similarity),
    WarpFamily(
        "homography",
        8,
        ("h00", "h01", "h02", "h10", "h11", "h12", "h20", "h21"),
        _homography_to_matrix,
        _matrix_to_homography,
    ),
):
    WARPS.add(_fam.name, _fam)


def get_warp(name: str) -> WarpFamily:
    """``get_warp("pseudo_similarity")`` etc.; see :data:`WARPS`."""
    return WARPS.get(name)


def compose_matrices(outer: torch.Tensor, inner: torch.Tensor) -> torch.Tensor:
    """``outer @ inner`` normalised by ``[2, 2]``: the IC-STN update ``dH @ H``."""
    return normalise_matrix(outer @ inner)


def rescale_normalised(mat: Array, ratio: float) -> Array:
    """Re-express a warp from one normalised frame in a concentric smaller one.

    If patch coordinates ``p`` relate to crop coordinates ``c`` by ``c = ratio * p``
    (a centred patch whose side is ``ratio`` times the crop's; 128/300 for the
    paper's patches), a warp ``H_c`` in crop coordinates is ``S^-1 H_c S`` in patch
    coordinates, ``S = diag(ratio, ratio, 1)``: the linear part is unchanged and
    the translation is divided by ``ratio``.
    """
    m, was_np = _as_torch(mat)
    s = torch.diag(torch.tensor([ratio, ratio, 1.0], dtype=m.dtype, device=m.device))
    s_inv = torch.diag(torch.tensor([1 / ratio, 1 / ratio, 1.0], dtype=m.dtype, device=m.device))
    return _back(s_inv @ m @ s, was_np)


__all__ = [
    "WARPS",
    "WarpFamily",
    "compose_matrices",
    "get_warp",
    "normalise_matrix",
    "rescale_normalised",
]
