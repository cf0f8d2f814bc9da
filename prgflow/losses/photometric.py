"""Photometric distances D(A, B) of the paper (Sec. "Loss Functions"), masked.

Each distance is a pure function ``f(a, b, mask=None, ...) -> scalar`` plus a
thin ``nn.Module``; the registry :data:`DISTANCES` maps the paper's shorthand
names (``L1``, ``Chab``, ``SSIM``, ``Robust``) to module factories.

    D_L1(A, B)     = E(|A - B|)
    D_Chab(A, B)   = E(((A - B)^2 + eps^2)^alpha)              (Sun et al. 2010: alpha = 0.45)
    D_SSIM(A, B)   = E((1 - SSIM(A, B)) / 2 + alpha |A - B|)   (Wang et al. 2004 SSIM)
    D_Robust(A, B) = E(rho(A - B, alpha_hat, c))               (Barron 2019, see robust.py)

Convention: images are ``[B, C, H, W]`` float tensors (any range; the SSIM
constants assume a data range of 1, i.e. images in [0, 1]).  ``mask`` is
``[B, 1, H, W]`` (or ``[B, C, H, W]``), 1 where a pixel is valid (e.g. the
``valid`` output of :func:`prgflow.geometry.warp_image`: the warped pixel came
from inside the source), 0 elsewhere; ``E`` is the mean over valid pixels and
channels.  A mask with no valid pixel gives a loss of 0 (and zero gradient),
not NaN.
"""

from __future__ import annotations

from typing import Callable

import torch
import torch.nn.functional as F
from torch import nn

from prgflow.errors import InputError
from prgflow.losses.robust import AdaptiveRobust
from prgflow.registry import Registry


def _check_pair(a: torch.Tensor, b: torch.Tensor, mask: torch.Tensor | None) -> None:
    if a.ndim != 4 or a.shape != b.shape:
        raise InputError(f"photometric distances need two [B, C, H, W] images of one shape, got {tuple(a.shape)} and {tuple(b.shape)}")
    if mask is not None:
        ok = mask.ndim == 4 and mask.shape[0] == a.shape[0] and mask.shape[2:] == a.shape[2:] and mask.shape[1] in (1, a.shape[1])
        if not ok:
            raise InputError(f"mask must be [B, 1 or C, H, W] matching {tuple(a.shape)}, got {tuple(mask.shape)}")


def masked_mean(values: torch.Tensor, mask: torch.Tensor | None) -> torch.Tensor:
    """Mean of ``[B, C, H, W]`` values over pixels where ``mask`` is 1 (all pixels if None)."""
    if mask is None:
        return values.mean()
    m = mask.to(values.dtype).expand_as(values)
    return (values * m).sum() / m.sum().clamp_min(1.0)


def l1_distance(a: torch.Tensor, b: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
    """D_L1 = E|A - B|."""
    _check_pair(a, b, mask)
    return masked_mean(torch.abs(a - b), mask)


def charbonnier_distance(
    a: torch.Tensor, b: torch.Tensor, mask: torch.Tensor | None = None, alpha: float = 0.45, eps: float = 1e-3
) -> torch.Tensor:
    """D_Chab = E(((A - B)^2 + eps^2)^alpha); alpha = 0.45 after Sun, Roth & Black (CVPR 2010)."""
    _check_pair(a, b, mask)
    return masked_mean(torch.pow((a - b) ** 2 + eps * eps, alpha), mask)


def gaussian_kernel1d(sigma: float, radius: int, dtype: torch.dtype = torch.float32) -> torch.Tensor:
    """Normalised 1-D Gaussian of ``2 radius + 1`` taps."""
    x = torch.arange(-radius, radius + 1, dtype=torch.float64)
    k = torch.exp(-0.5 * (x / sigma) ** 2)
    return (k / k.sum()).to(dtype)


def separable_filter(x: torch.Tensor, k1d: torch.Tensor, padding: str = "valid") -> torch.Tensor:
    """Depthwise ``k1d`` along rows then columns of ``[B, C, H, W]``; ``padding`` "valid" or "reflect"."""
    c = x.shape[1]
    r = (k1d.numel() - 1) // 2
    k = k1d.to(x.dtype).to(x.device)
    if padding == "reflect":
        x = F.pad(x, (r, r, r, r), mode="reflect")
    elif padding != "valid":
        raise InputError(f"padding must be 'valid' or 'reflect', got {padding!r}")
    x = F.conv2d(x, k.view(1, 1, 1, -1).expand(c, 1, 1, -1), groups=c)
    return F.conv2d(x, k.view(1, 1, -1, 1).expand(c, 1, -1, 1), groups=c)


def ssim_map(
    a: torch.Tensor, b: torch.Tensor, sigma: float = 1.5, radius: int = 5, data_range: float = 1.0, padding: str = "reflect"
) -> torch.Tensor:
    """Per-pixel SSIM (Wang et al. 2004, Eq. 13) with an 11-tap Gaussian window (sigma 1.5).

    ``K1 = 0.01``, ``K2 = 0.03``; population (biased) local variances, as in the
    original paper and ``skimage.metrics.structural_similarity(gaussian_weights=True,
    use_sample_covariance=False)``.  ``padding="valid"`` returns the
    ``(H - 2r) x (W - 2r)`` map of full windows only.
    """
    k = gaussian_kernel1d(sigma, radius, a.dtype)
    c1, c2 = (0.01 * data_range) ** 2, (0.03 * data_range) ** 2
    mu_a, mu_b = separable_filter(a, k, padding), separable_filter(b, k, padding)
    var_a = separable_filter(a * a, k, padding) - mu_a**2
    var_b = separable_filter(b * b, k, padding) - mu_b**2
    cov = separable_filter(a * b, k, padding) - mu_a * mu_b
    num = (2 * mu_a * mu_b + c1) * (2 * cov + c2)
    den = (mu_a**2 + mu_b**2 + c1) * (var_a + var_b + c2)
    return num / den


def erode_mask(mask: torch.Tensor, radius: int) -> torch.Tensor:
    """A pixel stays valid only if its whole ``(2r+1)^2`` window is valid (min-pool)."""
    return -F.max_pool2d(-mask.to(torch.float32), 2 * radius + 1, stride=1, padding=radius).to(mask.dtype)


def ssim_distance(
    a: torch.Tensor, b: torch.Tensor, mask: torch.Tensor | None = None, alpha: float = 0.15, sigma: float = 1.5, radius: int = 5
) -> torch.Tensor:
    """D_SSIM = E((1 - SSIM(A, B)) / 2 + alpha |A - B|).

    The paper does not give its alpha; 0.15 is the L1 weight of Godard et al.'s
    SSIM + L1 photometric loss (CVPR 2017), a common choice.  SSIM uses whole
    windows only: the mask is eroded by the window radius, so black pixels from
    outside the view never enter a window.
    """
    _check_pair(a, b, mask)
    s = (1.0 - ssim_map(a, b, sigma, radius)) / 2.0
    m_ssim = None if mask is None else erode_mask(mask, radius)
    out = masked_mean(s, m_ssim)
    if alpha:
        out = out + alpha * masked_mean(torch.abs(a - b), mask)
    return out


def robust_distance(
    a: torch.Tensor, b: torch.Tensor, penalty: Callable[[torch.Tensor], torch.Tensor], mask: torch.Tensor | None = None
) -> torch.Tensor:
    """D_Robust = E(rho(A - B)) with ``penalty`` e.g. an :class:`AdaptiveRobust` (learnable alpha)."""
    _check_pair(a, b, mask)
    return masked_mean(penalty(a - b), mask)


# --- thin modules -------------------------------------------------------------


class L1(nn.Module):
    def forward(self, a: torch.Tensor, b: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
        return l1_distance(a, b, mask)


class Charbonnier(nn.Module):
    def __init__(self, alpha: float = 0.45, eps: float = 1e-3) -> None:
        super().__init__()
        self.alpha, self.eps = alpha, eps

    def forward(self, a: torch.Tensor, b: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
        return charbonnier_distance(a, b, mask, self.alpha, self.eps)


class SSIM(nn.Module):
    def __init__(self, alpha: float = 0.15, sigma: float = 1.5) -> None:
        super().__init__()
        self.alpha, self.sigma = alpha, sigma
        self.radius = int(3.5 * sigma + 0.5)  # skimage's truncate = 3.5: 5 taps each side at sigma 1.5

    def forward(self, a: torch.Tensor, b: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
        return ssim_distance(a, b, mask, self.alpha, self.sigma, self.radius)


class Robust(nn.Module):
    """D_Robust with a learnable alpha (one, shared by the channels) and fixed scale ``c``."""

    def __init__(self, alpha_init: float = 1.0, scale: float = 0.1) -> None:
        super().__init__()
        self.penalty = AdaptiveRobust(channels=1, alpha_init=alpha_init, scale=scale)

    def forward(self, a: torch.Tensor, b: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
        return robust_distance(a, b, self.penalty, mask)


DISTANCES: Registry[Callable[[], nn.Module]] = Registry("photometric distance")
DISTANCES.add("L1", L1)
DISTANCES.add("Chab", Charbonnier)
DISTANCES.add("SSIM", SSIM)
DISTANCES.add("Robust", Robust)
