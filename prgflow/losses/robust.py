"""Barron's general and adaptive robust loss, in the form the PRGFlow paper writes it.

Barron, "A General and Adaptive Robust Loss Function", CVPR 2019 (arXiv
1701.03077), Eq. 1::

    rho(x, alpha, c) = |alpha - 2| / alpha * (((x / c)^2 / |alpha - 2| + 1)^(alpha / 2) - 1)

with the limits (Barron Eq. 2-8): alpha = 2 -> 0.5 (x/c)^2 (L2), alpha = 1 ->
sqrt((x/c)^2 + 1) - 1 (Charbonnier / pseudo-Huber), alpha = 0 ->
log(0.5 (x/c)^2 + 1) (Cauchy / Lorentzian), alpha -> -inf ->
1 - exp(-0.5 (x/c)^2) (Welsch).

PRGFlow (Sec. "Loss Functions", D_Robust) writes Barron's numerically safe
version (his Eq. 17, arXiv v2)::

    b = |2 - alpha_hat| + eps,   d = alpha_hat + eps if alpha_hat >= 0 else alpha_hat - eps
    rho = b / d * (((x / c)^2 / b + 1)^(d / 2) - 1)

and makes alpha learnable through ``alpha_hat = (2 - 2 eps_alpha) sigmoid(alpha)``,
which keeps ``alpha_hat`` in ``(0, 2)``.  Note: the paper uses ``rho`` itself as
the loss (no negative log-likelihood with Barron's partition function).  Barron
shows (his Sec. 2, "monotonic in alpha") that ``rho`` grows with ``alpha``, so
minimising ``rho`` alone drives ``alpha_hat`` towards 0 (Cauchy); a test pins
this down.
"""

from __future__ import annotations

import torch
from torch import nn

from prgflow.errors import InputError

EPS = 1e-5  # Barron's default epsilon for the safe form


def rho_safe(x: torch.Tensor, alpha: torch.Tensor | float, scale: torch.Tensor | float = 1.0, eps: float = EPS) -> torch.Tensor:
    """Elementwise robust penalty, the paper's / Barron's epsilon-safe form (see module doc)."""
    alpha_t = torch.as_tensor(alpha, dtype=x.dtype, device=x.device)
    scale_t = torch.as_tensor(scale, dtype=x.dtype, device=x.device)
    if bool((scale_t <= 0).any()):
        raise InputError(f"the robust loss scale c must be > 0, got {scale}")
    b = torch.abs(2.0 - alpha_t) + eps  # b = |2 - alpha| + eps
    d = torch.where(alpha_t >= 0, alpha_t + eps, alpha_t - eps)  # d = alpha +- eps
    z = (x / scale_t) ** 2
    return (b / d) * (torch.pow(z / b + 1.0, 0.5 * d) - 1.0)


def rho_exact(x: torch.Tensor, alpha: float, scale: float = 1.0) -> torch.Tensor:
    """Barron Eq. 1 with its closed-form limits at alpha = 2, 0, -inf (a reference, not for training)."""
    if scale <= 0:
        raise InputError(f"the robust loss scale c must be > 0, got {scale}")
    z = (x / scale) ** 2
    if alpha == 2.0:
        return 0.5 * z
    if alpha == 0.0:
        return torch.log1p(0.5 * z)
    if alpha == float("-inf"):
        return 1.0 - torch.exp(-0.5 * z)
    a2 = abs(alpha - 2.0)
    return a2 / alpha * (torch.pow(z / a2 + 1.0, alpha / 2.0) - 1.0)


def alpha_from_latent(latent: torch.Tensor, eps_alpha: float = 1e-3) -> torch.Tensor:
    """``alpha_hat = (2 - 2 eps_alpha) * e^a / (e^a + 1)``: the paper's learnable-alpha map into (0, 2)."""
    return (2.0 - 2.0 * eps_alpha) * torch.sigmoid(latent)


def latent_from_alpha(alpha_hat: float, eps_alpha: float = 1e-3) -> float:
    """Inverse of :func:`alpha_from_latent`, to initialise the latent at a chosen alpha in (0, 2)."""
    top = 2.0 - 2.0 * eps_alpha
    if not 0.0 < alpha_hat < top:
        raise InputError(f"initial alpha must lie in (0, {top}), got {alpha_hat}")
    p = torch.tensor(alpha_hat / top, dtype=torch.float64)
    return float(torch.log(p) - torch.log1p(-p))


class AdaptiveRobust(nn.Module):
    """Learnable-alpha robust penalty; one alpha per channel (the paper's ``alpha_i``).

    ``forward(residual)`` takes ``[B, C, H, W]`` residuals and returns the
    elementwise penalty ``[B, C, H, W]`` (reduce it with a mask yourself, see
    :func:`prgflow.losses.photometric.robust_distance`).
    """

    def __init__(self, channels: int = 1, alpha_init: float = 1.0, scale: float = 0.1, eps_alpha: float = 1e-3) -> None:
        super().__init__()
        if channels < 1:
            raise InputError(f"channels must be >= 1, got {channels}")
        self.eps_alpha = eps_alpha
        self.scale = float(scale)
        self.channels = channels
        self.alpha_latent = nn.Parameter(torch.full((channels,), latent_from_alpha(alpha_init, eps_alpha)))

    def alpha(self) -> torch.Tensor:
        return alpha_from_latent(self.alpha_latent, self.eps_alpha)

    def forward(self, residual: torch.Tensor) -> torch.Tensor:
        if residual.ndim != 4:
            raise InputError(f"expected residuals [B, C, H, W], got {tuple(residual.shape)}")
        c = residual.shape[1]
        alpha = self.alpha()
        if c != self.channels:
            if self.channels != 1:
                raise InputError(f"robust loss built for {self.channels} channels, got {c}")
            alpha = alpha.expand(c)
        return rho_safe(residual, alpha.view(1, c, 1, 1).to(residual.dtype), self.scale)
