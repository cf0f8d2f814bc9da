"""The deployment graph of a PRGFlow stack: same blocks, same maths, export-friendly warping.

For the pseudo-similarity family (blocks ``T``, ``S``, ``PS``) every warp is
``x' = a x + t`` per axis, so bilinear sampling is *separable*: with
``p_i`` the source pixel coordinate of output pixel ``i``, the bilinear weight
of source pixel ``j`` is the hat function ``max(0, 1 - |p_i - j|)``
(zero outside the image = ``grid_sample(padding_mode="zeros")``), and

    warped = W_y @ P1 @ W_x^T        (W_y, W_x: [128, 128] per pair)

which is exactly ``grid_sample`` (bilinear, ``align_corners=False``) but runs as
two small matrix products instead of ONNX Runtime's scalar GridSample kernel.
Warps compose on the parameters (IC-STN, ``H_k = dH_k @ H_{k-1}``):

    a_k = a'_k a_{k-1},   t_k = a'_k t_{k-1} + t'_k

Convention: input ``x`` float ``[B, 2C, 128, 128]`` in [0, 1], P1's channels
first; output ``[s, tx, ty]`` per block in the normalised coordinates of the
300 px crop (prgflow.data.pairs).  Normalised coordinates are
``align_corners=False`` ([-1, 1] at the outer pixel edges); on the 128 px patch
the translation is ``t / r`` with ``r = 128 / 300`` (prgflow.models.stack).
The half-resolution variant (``resolution=64``) starts with the 2 x 2 box
average as two constant matrix products, ``B @ P @ B^T`` (``B``: [64, 128],
0.5 at ``(i, 2i)`` and ``(i, 2i + 1)``), equal to ``avg_pool2d(P, 2)``, and
warps its 64 px patches with 64 x 64 matrices.
A stack with a yaw block (similarity) keeps the network's own ``grid_sample`` warp.
"""

from __future__ import annotations

import torch
from torch import nn

from prgflow.errors import DeployError

SEPARABLE_KINDS = ("T", "S", "PS")


def pixel_centres(size: int) -> torch.Tensor:
    """Normalised coordinates of the ``size`` pixel centres (``align_corners=False``)."""
    return (torch.arange(size, dtype=torch.float32) * 2 + 1) / size - 1


def hat_weights(src_px: torch.Tensor, pixels: torch.Tensor) -> torch.Tensor:
    """``[B, N]`` source pixel coordinates -> ``[B, N, len(pixels)]`` weights ``max(0, 1 - |p - j|)``."""
    return torch.relu(1.0 - torch.abs(src_px.unsqueeze(-1) - pixels))


def box_average_matrix(size_in: int, size_out: int) -> torch.Tensor:
    """``[size_out, size_in]``: row ``i`` averages input pixels ``[i f, (i + 1) f)``, ``f = size_in / size_out``."""
    f = size_in // size_out
    if f * size_out != size_in:
        raise DeployError(f"{size_out} px does not divide {size_in} px")
    rows = torch.arange(size_in) // f
    return (rows.unsqueeze(0) == torch.arange(size_out).unsqueeze(1)).to(torch.float32) / f


def separable_warp(img: torch.Tensor, a: torch.Tensor, tx: torch.Tensor, ty: torch.Tensor) -> torch.Tensor:
    """``I2(x) = I1(H^-1 x)`` for ``H = [[a, 0, tx], [0, a, ty]]`` in the *patch's* normalised coordinates.

    ``img`` ``[B, C, H, W]``; ``a``, ``tx``, ``ty`` ``[B]``.  Equals
    ``prgflow.geometry.warp_image(img, H)`` (bilinear, zeros outside).
    """
    _, _, h, w = img.shape
    return _separable(img, a, tx, ty, pixel_centres(w).to(img), pixel_centres(h).to(img),
                      torch.arange(w, dtype=img.dtype), torch.arange(h, dtype=img.dtype))


def _separable(img, a, tx, ty, u, v, jx, jy) -> torch.Tensor:
    w, h = u.shape[0], v.shape[0]
    src_u = (u - tx[:, None]) / a[:, None]  # H^-1 x
    src_v = (v - ty[:, None]) / a[:, None]
    wy = hat_weights(((src_v + 1) * h - 1) / 2, jy)  # [B, H_out, H_in]; pixel = ((X + 1) W - 1) / 2
    # W_x^T built in place ([B, W_in, W_out]; the hat is symmetric): no Transpose node in the graph
    wx_t = hat_weights(jx.unsqueeze(0), (((src_u + 1) * w - 1) / 2).unsqueeze(1))
    return wy.unsqueeze(1) @ img @ wx_t.unsqueeze(1)


class DeployNet(nn.Module):
    """Re-implements ``PRGFlowNet.forward`` on warp parameters; returns the last block's ``[B, 3]``.

    Tests and every export check it against the network's own forward, so a
    change of ``PRGFlowNet`` that this rewrite misses fails loudly.
    """

    def __init__(self, net: nn.Module) -> None:
        super().__init__()
        kinds = tuple(getattr(net, "kinds", ()))
        if not kinds or any(k not in SEPARABLE_KINDS for k in kinds):
            raise DeployError(f"separable warping needs T/S/PS blocks only, this stack has {kinds}; export with warp='gridsample'")
        self.net = net  # its blocks and its input normalisation are reused, not copied
        self.blocks = net.blocks
        self.kinds = kinds
        self.c = int(net.in_channels)
        self.ic = bool(net.inverse_compositional)
        self.inv_ratio = 1.0 / float(net.crop_ratio)
        self.resolution = int(getattr(net, "resolution", 128))
        # constant grids as buffers: no arange in the graph (TFLite has no IOTA kernel)
        self.register_buffer("u", pixel_centres(self.resolution), persistent=False)
        self.register_buffer("j", torch.arange(self.resolution, dtype=torch.float32), persistent=False)
        box = box_average_matrix(128, self.resolution)
        self.register_buffer("box", box, persistent=False)
        self.register_buffer("box_t", box.t().contiguous(), persistent=False)

    def block_input(self, inp: torch.Tensor) -> torch.Tensor:
        # the network's own per-block input normalisation (PRGFlowNet._standardise)
        return self.net._standardise(inp)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        c = self.c
        if self.resolution != x.shape[-1]:
            x = self.box @ x @ self.box_t  # = avg_pool2d (PRGFlowNet.forward)
        p1, p2 = x[:, :c], x[:, c:]
        b = x.shape[0]
        a = torch.ones(b, dtype=x.dtype, device=x.device)
        tx = torch.zeros_like(a)
        ty = torch.zeros_like(a)
        for k, (kind, block) in enumerate(zip(self.kinds, self.blocks)):
            if self.ic and k > 0:
                warped = _separable(p1, a, tx * self.inv_ratio, ty * self.inv_ratio, self.u, self.u, self.j, self.j)
                inp = torch.cat([warped, p2], dim=1)
            else:
                inp = x
            d = block(self.block_input(inp))
            if kind == "T":  # dH = [[1, 0, d0], [0, 1, d1]]
                tx, ty = tx + d[:, 0], ty + d[:, 1]
            elif kind == "S":  # dH = diag(1 + d0, 1 + d0, 1)
                s = 1 + d[:, 0]
                a, tx, ty = s * a, s * tx, s * ty
            else:  # PS
                s = 1 + d[:, 0]
                a, tx, ty = s * a, s * tx + d[:, 1], s * ty + d[:, 2]
        return torch.stack([a - 1, tx, ty], dim=-1)
