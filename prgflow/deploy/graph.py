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
average (``AveragePool``, as the network) and warps its 64 px patches with
64 x 64 matrices.  The graph carries no shape arithmetic (batch ``-1``,
constant pixel counts, the identity's parameters as absent nodes), which ONNX
Runtime would otherwise run node by node at every call of a dynamic-batch graph.
A stack with a yaw block (similarity) keeps the network's own ``grid_sample`` warp.
"""

from __future__ import annotations

import torch
from torch import nn

from prgflow.data.pairs import PATCH_SIZE
from prgflow.errors import DeployError

SEPARABLE_KINDS = ("T", "S", "PS")


def pixel_centres(size: int) -> torch.Tensor:
    """Normalised coordinates of the ``size`` pixel centres (``align_corners=False``)."""
    return (torch.arange(size, dtype=torch.float32) * 2 + 1) / size - 1


def separable_warp(img: torch.Tensor, a: torch.Tensor, tx: torch.Tensor, ty: torch.Tensor) -> torch.Tensor:
    """``I2(x) = I1(H^-1 x)`` for ``H = [[a, 0, tx], [0, a, ty]]`` in the *patch's* normalised coordinates.

    ``img`` ``[B, C, H, W]``; ``a``, ``tx``, ``ty`` ``[B]``.  Equals
    ``prgflow.geometry.warp_image(img, H)`` (bilinear, zeros outside).
    """
    _, _, h, w = img.shape
    return _separable(img, a, tx, ty, pixel_centres(w).to(img), pixel_centres(h).to(img),
                      torch.arange(w, dtype=img.dtype), torch.arange(h, dtype=img.dtype))


def _separable(img, a, tx, ty, u, v, jx, jy) -> torch.Tensor:
    """As :func:`separable_warp`; ``a``, ``tx``, ``ty`` may be None (1, 0, 0: no node in the graph).

    The hat weight of output pixel ``i`` and source pixel ``j`` is
    ``max(0, 1 - |d_i + (i - j)|)`` with ``d_i = p_i - i`` the displacement in pixels
    and ``i - j`` a constant integer matrix: the same number as ``max(0, 1 - |p_i - j|)``,
    but no tensor of the graph holds a coordinate that spans the patch (the
    displacement comes from the warp parameters directly, :func:`_displacement`).
    Quantised to 8 bits such a coordinate has half-pixel steps, and the int8 TFLite
    warp was off by pixels; here every tensor of the warp spans a few pixels at most,
    and the sum and its clip are one int8 ``ADD`` with a fused ``RELU_N1_TO_1``
    (:func:`_hat_of_half`; docs/deployment.md).
    """
    w, h = u.shape[0], v.shape[0]
    # half the displacement in pixels, (p_i - i) / 2 = (X_src - X_i) W / 4  (pixel = ((X + 1) W - 1) / 2)
    hv, hu = _displacement(v, a, ty) * (h / 4), _displacement(u, a, tx) * (w / 4)
    wy = _hat_of_half(hv.unsqueeze(-1) + (jy.unsqueeze(1) - jy) / 2)  # [B, H_out, H_in]
    # W_x^T built in place ([B, W_in, W_out]): no Transpose node in the graph
    wx_t = _hat_of_half(hu.unsqueeze(1) + (jx - jx.unsqueeze(1)) / 2)
    return wy.unsqueeze(1) @ img @ wx_t.unsqueeze(1)


def _hat_of_half(e: torch.Tensor) -> torch.Tensor:
    """``max(0, 1 - |d|)`` from ``e = d / 2``, as ``relu(1 - 2 |clip(e, -1, 1)|)``.

    The clip at +-1 is one fused ``RELU_N1_TO_1`` of the int8 ``ADD`` before it, but
    8 bits hold +-1 only to about 0.004: clipped at ``|d| = 1``, every weight outside
    the hat's support came out as 0.004 instead of 0, and 127 of them in a row added
    up to a third of a pixel value (ResNet4 large, docs/deployment.md). Clipped at
    ``|d| = 2`` they are about -1 before the ReLU, which makes them exactly 0.
    """
    return torch.relu(1.0 - 2.0 * torch.abs(torch.nn.functional.hardtanh(e)))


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

    def block_input(self, inp: torch.Tensor) -> torch.Tensor:
        """``PRGFlowNet._standardise`` written without shape arithmetic: each patch to zero mean, unit std.

        The batch is ``-1`` and the pixel count a constant, so the graph has no
        Shape/Gather/ReduceProd nodes (the unbiased std's ``N - 1`` included), and
        every tensor is at most 3-D before the blocks (the Edge TPU's rule).
        """
        c, r = self.c, self.resolution  # python ints: a traced ``inp.shape`` would put Shape nodes in the graph
        n = c * r * r
        parts = inp.reshape(-1, 2, n)
        centred = parts - self._patch_mean(parts)
        std = torch.sqrt(self._patch_mean(centred * centred) * (n / (n - 1)))  # unbiased, as torch.std
        # a multiply by the reciprocal, not a divide: TFLite's int8 DIV of the 128 px patch by its std
        # was off by more than the values themselves (docs/deployment.md); in float32 this is within an ulp or two of it
        return (centred * (1.0 / (std + 1e-3))).reshape(-1, 2 * c, r, r)

    def _patch_mean(self, parts: torch.Tensor) -> torch.Tensor:
        """The mean of each patch of ``parts`` ``[B, 2, n]`` as ``[B, 2, 1]``, in two reductions of ``r`` and ``c r`` values.

        The same number as one mean over ``n = c r r`` values, but TFLite's int8 MEAN over the 16,384 values of a
        128 px patch lost it (relative error 2.3 on a training pair; 0.06 over the 4,096 of a 64 px patch), which
        moved the full-int8 ResNet4 large by 2 px; a mean of row means keeps every reduction at 128 values.
        """
        c, r = self.c, self.resolution
        rows = parts.reshape(-1, 2 * c * r, r).mean(dim=2)  # [B, 2 c r]: every row's mean
        return rows.reshape(-1, 2, c * r).mean(dim=2, keepdim=True)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        c = self.c
        if self.resolution != PATCH_SIZE:
            x = torch.nn.functional.avg_pool2d(x, PATCH_SIZE // self.resolution)  # as PRGFlowNet.forward
        p1, p2 = x[:, :c], x[:, c:]
        # the warp so far, H = [[a, 0, tx], [0, a, ty]]; None = the identity's 1 or 0 (no node in the graph)
        a = tx = ty = None
        for k, (kind, block) in enumerate(zip(self.kinds, self.blocks)):
            if self.ic and k > 0:
                warped = _separable(p1, a, _scaled(tx, self.inv_ratio), _scaled(ty, self.inv_ratio), self.u, self.u, self.j, self.j)
                inp = torch.cat([warped, p2], dim=1)
            else:
                inp = x
            d = block(self.block_input(inp))
            if kind == "T":  # dH = [[1, 0, d0], [0, 1, d1]]
                tx, ty = _plus(tx, d[:, 0]), _plus(ty, d[:, 1])
            elif kind == "S":  # dH = diag(1 + d0, 1 + d0, 1)
                s = 1 + d[:, 0]
                a, tx, ty = _times(s, a, one=True), _times(s, tx), _times(s, ty)
            else:  # PS
                s = 1 + d[:, 0]
                a, tx, ty = _times(s, a, one=True), _plus(_times(s, tx), d[:, 1]), _plus(_times(s, ty), d[:, 2])
        zero = d[:, :1] * 0  # [B, 1]: the shape of a component the stack never set
        return torch.cat([_column(a, zero, -1.0), _column(tx, zero), _column(ty, zero)], dim=1)


def _displacement(u: torch.Tensor, a: torch.Tensor | None, t: torch.Tensor | None) -> torch.Tensor:
    """``H^-1 x - x`` per axis in normalised units: ``(u - t) / a - u = u (1/a - 1) - t/a``.

    ``[B, N]``, or ``[B, 1]`` for a pure shift (the same for every pixel). Written
    from the parameters, never from the coordinate ``(u - t) / a``: every tensor
    here is small (the motion, not the patch).
    """
    if a is None:
        if t is None:
            raise DeployError("a warp between blocks needs a zoom or a shift")  # pragma: no cover  (k > 0 always has one)
        return (t * -1.0)[:, None]  # a MUL, not a NEG (which the Edge TPU lacks)
    inv = 1.0 / a
    d = u * (inv - 1.0)[:, None]
    return d if t is None else d - (t * inv)[:, None]


def _plus(v: torch.Tensor | None, w: torch.Tensor) -> torch.Tensor:
    return w if v is None else v + w


def _times(s: torch.Tensor, v: torch.Tensor | None, one: bool = False) -> torch.Tensor | None:
    """``s * v``, where ``v = None`` stands for 1 (``one``: the zoom) or 0 (a shift)."""
    if v is None:
        return s if one else None
    return s * v


def _scaled(v: torch.Tensor | None, factor: float) -> torch.Tensor | None:
    return None if v is None else v * factor


def _column(v: torch.Tensor | None, zero: torch.Tensor, offset: float = 0.0) -> torch.Tensor:
    return zero if v is None else (v + offset).unsqueeze(1)
