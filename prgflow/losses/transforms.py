"""Input transforms of the paper's losses and inputs: I, G, Z(.), C(.).

    I      the image as it is (RGB, or grey if the network is grey)
    G      grey: ITU-R BT.601 luma 0.299 R + 0.587 G + 0.114 B (as OpenCV)
    Z(x)   high-pass: x minus its Gaussian blur (sigma 2 px, reflect border)
    C(x)   cornerness of grey(x).  The paper used SuperPoint's heatmap; its
           weights cannot be fetched here, so C is a differentiable classical
           Harris response (Harris & Stephens 1988), R = det(M) - k tr(M)^2 with
           M the 3x3-Sobel structure tensor summed over a ``block x block`` box,
           exactly OpenCV's ``cornerHarris`` (same Sobel scale, reflect-101
           border), divided by each image's max |R| so that it is a heatmap in
           [-1, 1] like SuperPoint's (whose output lies in [0, 1]).  Shi-Tomasi's
           minimum eigenvalue is available as ``method="shi_tomasi"``.

Convention: every transform maps ``[B, C, H, W]`` float tensors to
``[B, C', H, W]`` (same size, pixel-aligned) and is differentiable.  Leaves
(``I``, ``G``) take no argument; operators (``Z``, ``C``) take one transform.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import torch
import torch.nn.functional as F

from prgflow.errors import InputError
from prgflow.losses.photometric import gaussian_kernel1d, separable_filter
from prgflow.registry import Registry

LUMA = (0.299, 0.587, 0.114)


def _check(x: torch.Tensor) -> None:
    if x.ndim != 4:
        raise InputError(f"transforms need [B, C, H, W] images, got shape {tuple(x.shape)}")


def identity(x: torch.Tensor) -> torch.Tensor:
    _check(x)
    return x


def grey(x: torch.Tensor) -> torch.Tensor:
    """RGB ``[B, 3, H, W]`` -> luma ``[B, 1, H, W]``; grey input is returned as is."""
    _check(x)
    if x.shape[1] == 1:
        return x
    if x.shape[1] != 3:
        raise InputError(f"grey needs 1 or 3 channels, got {x.shape[1]}")
    w = torch.tensor(LUMA, dtype=x.dtype, device=x.device).view(1, 3, 1, 1)
    return (x * w).sum(dim=1, keepdim=True)


def high_pass(x: torch.Tensor, sigma: float = 2.0) -> torch.Tensor:
    """Z(x) = x - G_sigma * x (Gaussian blur, reflect border)."""
    _check(x)
    radius = int(3.5 * sigma + 0.5)
    if min(x.shape[2:]) <= radius:
        raise InputError(f"image of {tuple(x.shape[2:])} px is too small for a high-pass of sigma {sigma}")
    return x - separable_filter(x, gaussian_kernel1d(sigma, radius, x.dtype), padding="reflect")


def _sobel(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    # 3x3 Sobel, x derivative = [1 2 1]^T (x) [-1 0 1], reflect-101 border (OpenCV BORDER_DEFAULT)
    c = x.shape[1]
    smooth = torch.tensor([1.0, 2.0, 1.0], dtype=x.dtype, device=x.device)
    diff = torch.tensor([-1.0, 0.0, 1.0], dtype=x.dtype, device=x.device)
    kx = (smooth[:, None] * diff[None, :]).expand(c, 1, 3, 3)
    ky = (diff[:, None] * smooth[None, :]).expand(c, 1, 3, 3)
    xp = F.pad(x, (1, 1, 1, 1), mode="reflect")
    return F.conv2d(xp, kx, groups=c), F.conv2d(xp, ky, groups=c)


def _box_sum(x: torch.Tensor, block: int) -> torch.Tensor:
    lo = (block - 1) // 2
    hi = block - 1 - lo
    xp = F.pad(x, (lo, hi, lo, hi), mode="reflect")
    return F.avg_pool2d(xp, block, stride=1) * (block * block)


def structure_tensor(x: torch.Tensor, block: int = 5) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """``(Sxx, Sxy, Syy)`` of grey ``[B, 1, H, W]``: OpenCV ``cornerEigenValsVecs`` (Sobel 3, scale 1/(4 block))."""
    if block < 1:
        raise InputError(f"block size must be >= 1, got {block}")
    gx, gy = _sobel(x)
    scale = 1.0 / (4.0 * block)  # OpenCV: 1 / ((1 << (ksize - 1)) * blockSize) for float images
    gx, gy = gx * scale, gy * scale
    return _box_sum(gx * gx, block), _box_sum(gx * gy, block), _box_sum(gy * gy, block)


def harris_response(x: torch.Tensor, block: int = 5, k: float = 0.04) -> torch.Tensor:
    """R = det(M) - k tr(M)^2 (Harris & Stephens 1988), on grey(x)."""
    a, b, c = structure_tensor(grey(x), block)
    return a * c - b * b - k * (a + c) ** 2


def shi_tomasi_response(x: torch.Tensor, block: int = 5) -> torch.Tensor:
    """Smaller eigenvalue of M (Shi & Tomasi 1994), as OpenCV ``cornerMinEigenVal``."""
    a, b, c = structure_tensor(grey(x), block)
    a, c = 0.5 * a, 0.5 * c
    return (a + c) - torch.sqrt((a - c) ** 2 + b * b + 1e-20)  # eps keeps the sqrt differentiable at 0


CORNERNESS: Registry[Callable[..., torch.Tensor]] = Registry("cornerness method")
CORNERNESS.add("harris", harris_response)
CORNERNESS.add("shi_tomasi", shi_tomasi_response)


def cornerness(x: torch.Tensor, method: str = "harris", block: int = 5) -> torch.Tensor:
    """C(x): the cornerness response divided by each image's max |response| (a [-1, 1] heatmap)."""
    _check(x)
    r = CORNERNESS.get(method)(x, block=block)
    peak = r.detach().abs().amax(dim=(1, 2, 3), keepdim=True).clamp_min(1e-12)
    return r / peak


@dataclass(frozen=True)
class TransformKind:
    """A named transform: ``arity`` 0 (a leaf applied to the image) or 1 (an operator)."""

    name: str
    arity: int
    fn: Callable[[torch.Tensor], torch.Tensor]
    support: int  # radius in px of the neighbourhood one output pixel depends on


TRANSFORMS: Registry[TransformKind] = Registry("input transform")
for _t in (
    TransformKind("I", 0, identity, 0),
    TransformKind("G", 0, grey, 0),
    TransformKind("Z", 1, high_pass, int(3.5 * 2.0 + 0.5)),  # Gaussian radius at sigma 2
    TransformKind("C", 1, cornerness, 1 + 5 // 2),  # Sobel 1 + box block 5
):
    TRANSFORMS.add(_t.name, _t)


@dataclass(frozen=True)
class TransformExpr:
    """A parsed transform such as ``C(I)``: ``kind`` applied to ``arg`` (None for a leaf)."""

    kind: str
    arg: "TransformExpr | None" = None

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        inner = x if self.arg is None else self.arg(x)
        return TRANSFORMS.get(self.kind).fn(inner)

    @property
    def support(self) -> int:
        return TRANSFORMS.get(self.kind).support + (0 if self.arg is None else self.arg.support)

    def __str__(self) -> str:
        return self.kind if self.arg is None else f"{self.kind}({self.arg})"


# --- the network's input representation (paper Table "DiffInputs") ----------------------

NETWORK_INPUTS = ("I", "G", "Z(I)", "Z(G)")


def network_input(x: torch.Tensor, spec: str = "I") -> torch.Tensor:
    """The stacked network input ``[B, 2C, H, W]`` in [0, 1] as representation ``spec``.

    ``I`` and ``G`` leave ``x`` as it is (grey or RGB is already decided by the
    channel count); ``Z(I)`` / ``Z(G)`` replace every channel by its high-pass
    ``Z``, shifted by 0.5 so that a flat patch reads mid-grey as before.
    """
    if spec not in NETWORK_INPUTS:
        raise InputError(f"unknown network input {spec!r}; use one of {NETWORK_INPUTS}")
    if spec.startswith("Z"):
        return 0.5 + high_pass(x)  # high_pass is per channel, so P1 and P2 stay apart
    return x
