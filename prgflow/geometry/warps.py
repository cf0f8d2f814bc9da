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

All functions take torch tensors of shape ``[..., n]`` / ``[..., 3, 3]`` or NumPy
arrays (and lists), which are computed in NumPy float64 and come back as NumPy:
NumPy callers (the odometry, the data pipeline) never import torch.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from prgflow.errors import InputError
from prgflow.registry import Registry

if TYPE_CHECKING:
    import torch

Array = Any  # a torch.Tensor or a NumPy array of the shapes above


def is_tensor(x: object) -> bool:
    """Whether ``x`` is a torch tensor, told without importing torch (a NumPy caller never loads it)."""
    return type(x).__module__.split(".")[0] == "torch"


class _NumPyOps:
    """The few array operations of this module, on NumPy (float64 for anything given as a list or array)."""

    stack = staticmethod(lambda xs: np.stack(xs, axis=-1))
    cat = staticmethod(lambda xs: np.concatenate(xs, axis=-1))
    cos, sin, sqrt, atan2 = np.cos, np.sin, np.sqrt, np.arctan2
    inv = staticmethod(np.linalg.inv)

    @staticmethod
    def eye(ref, batch_shape: tuple[int, ...]):
        return np.broadcast_to(np.eye(3, dtype=ref.dtype), (*batch_shape, 3, 3)).copy()

    @staticmethod
    def const(values, ref):
        return np.asarray(values, dtype=ref.dtype)


class _TorchOps:
    """The same operations on torch tensors (dtype and device of the reference tensor)."""

    @staticmethod
    def _torch():
        import torch

        return torch

    stack = staticmethod(lambda xs: _TorchOps._torch().stack(xs, dim=-1))
    cat = staticmethod(lambda xs: _TorchOps._torch().cat(xs, dim=-1))
    cos = staticmethod(lambda x: _TorchOps._torch().cos(x))
    sin = staticmethod(lambda x: _TorchOps._torch().sin(x))
    sqrt = staticmethod(lambda x: _TorchOps._torch().sqrt(x))
    atan2 = staticmethod(lambda y, x: _TorchOps._torch().atan2(y, x))
    inv = staticmethod(lambda m: _TorchOps._torch().linalg.inv(m))

    @staticmethod
    def eye(ref, batch_shape: tuple[int, ...]):
        eye = _TorchOps._torch().eye(3, dtype=ref.dtype, device=ref.device)
        return eye.expand(*batch_shape, 3, 3).clone()

    @staticmethod
    def const(values, ref):
        return _TorchOps._torch().tensor(values, dtype=ref.dtype, device=ref.device)


def _ops(x: Array):
    return _TorchOps if is_tensor(x) else _NumPyOps


def as_array(x: Array) -> Array:
    """A torch tensor as it is; anything else as a float64 NumPy array."""
    return x if is_tensor(x) else np.asarray(x, dtype=np.float64)


def normalise_matrix(mat: Array) -> Array:
    """Divide a homography by its ``[2, 2]`` entry (projective scale)."""
    return mat / mat[..., 2:3, 2:3]


# --- vector -> matrix ---------------------------------------------------------


def _translation_to_matrix(v: Array) -> Array:
    m = _ops(v).eye(v, v.shape[:-1])
    m[..., 0, 2] = v[..., 0]
    m[..., 1, 2] = v[..., 1]
    return m


def _scale_to_matrix(v: Array) -> Array:
    m = _ops(v).eye(v, v.shape[:-1])
    m[..., 0, 0] = 1 + v[..., 0]
    m[..., 1, 1] = 1 + v[..., 0]
    return m


def _pseudo_similarity_to_matrix(v: Array) -> Array:
    m = _ops(v).eye(v, v.shape[:-1])
    m[..., 0, 0] = 1 + v[..., 0]
    m[..., 1, 1] = 1 + v[..., 0]
    m[..., 0, 2] = v[..., 1]
    m[..., 1, 2] = v[..., 2]
    return m


def _similarity_to_matrix(v: Array) -> Array:
    xp = _ops(v)
    m = xp.eye(v, v.shape[:-1])
    c = (1 + v[..., 0]) * xp.cos(v[..., 3])
    s = (1 + v[..., 0]) * xp.sin(v[..., 3])
    m[..., 0, 0] = c
    m[..., 0, 1] = -s
    m[..., 1, 0] = s
    m[..., 1, 1] = c
    m[..., 0, 2] = v[..., 1]
    m[..., 1, 2] = v[..., 2]
    return m


def _homography_to_matrix(v: Array) -> Array:
    xp = _ops(v)
    flat = xp.cat([v, 0 * v[..., :1]]) + xp.const([1, 0, 0, 0, 1, 0, 0, 0, 0], v)
    flat[..., 8] = 1
    return flat.reshape(*v.shape[:-1], 3, 3)


# --- matrix -> vector (least-squares projection where not closed) --------------


def _matrix_to_translation(m: Array) -> Array:
    m = normalise_matrix(m)
    return _ops(m).stack([m[..., 0, 2], m[..., 1, 2]])


def _ls_zoom(m: Array) -> Array:
    # argmin_z ||A - z I||_F over the 2x2 linear part A  ->  z = trace(A) / 2
    return 0.5 * (m[..., 0, 0] + m[..., 1, 1])


def _matrix_to_scale(m: Array) -> Array:
    m = normalise_matrix(m)
    return (_ls_zoom(m) - 1)[..., None]


def _matrix_to_pseudo_similarity(m: Array) -> Array:
    m = normalise_matrix(m)
    return _ops(m).stack([_ls_zoom(m) - 1, m[..., 0, 2], m[..., 1, 2]])


def _matrix_to_similarity(m: Array) -> Array:
    xp = _ops(m)
    m = normalise_matrix(m)
    # argmin_{a,b} ||A - [[a,-b],[b,a]]||_F  ->  a = (A00+A11)/2, b = (A10-A01)/2
    a = 0.5 * (m[..., 0, 0] + m[..., 1, 1])
    b = 0.5 * (m[..., 1, 0] - m[..., 0, 1])
    zoom = xp.sqrt(a * a + b * b)
    yaw = xp.atan2(b, a)
    return xp.stack([zoom - 1, m[..., 0, 2], m[..., 1, 2], yaw])


def _matrix_to_homography(m: Array) -> Array:
    m = normalise_matrix(m)
    flat = m.reshape(*m.shape[:-2], 9)[..., :8]
    return flat - _ops(m).const([1, 0, 0, 0, 1, 0, 0, 0], m)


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
    _to_matrix: Callable[[Array], Array]
    _to_vector: Callable[[Array], Array]

    def to_matrix(self, vec: Array) -> Array:
        v = as_array(vec)
        if v.shape[-1:] != (self.n_params,):
            raise InputError(
                f"{self.name} warp needs {self.n_params} parameters {self.names}, got shape {tuple(v.shape)}"
            )
        return self._to_matrix(v)

    def to_vector(self, mat: Array) -> Array:
        m = as_array(mat)
        if tuple(m.shape[-2:]) != (3, 3):
            raise InputError(f"expected [..., 3, 3] warp matrices, got shape {tuple(m.shape)}")
        return self._to_vector(m)

    def identity(self, *batch: int, dtype: "torch.dtype | None" = None) -> "torch.Tensor":
        """Zero vectors ``[*batch, n]`` as a torch tensor (float32 unless ``dtype`` says otherwise)."""
        import torch

        return torch.zeros(*batch, self.n_params, dtype=dtype or torch.float32)

    def compose(self, outer: Array, inner: Array) -> Array:
        """Vector of ``M(outer) @ M(inner)``: apply ``inner`` first, then ``outer``."""
        a = as_array(outer)
        b = as_array(inner)
        if is_tensor(a) and not is_tensor(b):
            b = _TorchOps.const(b.tolist(), a)
        elif is_tensor(b) and not is_tensor(a):
            a = a.astype(np.float64)
            b = b.detach().cpu().numpy().astype(np.float64)
        return self._to_vector(self._to_matrix(a) @ self._to_matrix(b))

    def inverse(self, vec: Array) -> Array:
        v = as_array(vec)
        return self._to_vector(_ops(v).inv(self._to_matrix(v)))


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


def compose_matrices(outer: Array, inner: Array) -> Array:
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
    m = as_array(mat)
    xp = _ops(m)
    s = xp.const([[ratio, 0, 0], [0, ratio, 0], [0, 0, 1.0]], m)
    s_inv = xp.const([[1 / ratio, 0, 0], [0, 1 / ratio, 0], [0, 0, 1.0]], m)
    return s_inv @ m @ s


__all__ = [
    "WARPS",
    "WarpFamily",
    "as_array",
    "compose_matrices",
    "get_warp",
    "is_tensor",
    "normalise_matrix",
    "rescale_normalised",
]
