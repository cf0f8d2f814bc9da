"""The lean ONNX deployment graph of a PRGFlow stack: the network's maths in about half the nodes.

At batch 1 the small stacks spend as much time dispatching small operators as
convolving (ONNX Runtime runs a graph node by node, about 1 us a node plus its
work; docs/deployment.md), so this rewrite of :class:`prgflow.deploy.graph.DeployNet`
counts nodes and passes over the patch:

* **the warp state** is one ``[B, 4]`` tensor ``w = [a, tx, ty, 1]`` for
  ``H = [[a, 0, tx], [0, a, ty]]``; each block's last linear layer writes its
  increment straight into that layout (its rows copied to the positions they change,
  zero rows elsewhere: :func:`deploy_block`), so ``H_k = dH_k @ H_{k-1}`` is one or
  two element-wise nodes (``T``: ``w + d``; ``S``: ``w * (1 + d)``);
* **the sampling weights**: ``w / a = [1, tx/a, ty/a, 1/a]`` times a constant
  ``[4, 2N]`` basis (:func:`sampling_basis`) is the source coordinate ``p_i`` of every
  output row and column; ``p_i - j`` for every source pixel ``j`` is one broadcast
  ``Sub`` for both axes, the hat ``max(0, 1 - |.|)`` is ``HardSigmoid(Abs(.))``, and
  ``warped = W_y @ P1 @ W_x^T`` (separable bilinear, zeros outside, as
  prgflow.deploy.graph). Before the first zoom block ``a = 1`` exactly and ``w`` is
  ``w / a`` already;
* **the standardisation** (:func:`standardise`, seven nodes): P2's is computed once
  for every block, block 0 standardises both patches in one pass.

``p_i - j`` spans the patch, which 8-bit tensors cannot hold, so this graph is for
float glue: ONNX Runtime fp32, its int8 (which quantises only Conv and Gemm) and
OpenVINO; the full-int8 TFLite path keeps :class:`~prgflow.deploy.graph.DeployNet`.

Convention: as :mod:`prgflow.deploy.graph`: input ``[B, 2C, 128, 128]`` in [0, 1],
P1's channels first; output ``[B, 3]`` = ``[s, tx, ty]`` of the last block
(``s = a - 1``) in the normalised, ``align_corners=False`` coordinates of the 300 px
crop; on the patch the translation is ``t / r``, ``r`` the crop ratio (128 / 300).
"""

from __future__ import annotations

import copy
import math

import torch
from torch import nn

from prgflow.data.pairs import PATCH_SIZE
from prgflow.deploy.graph import SEPARABLE_KINDS
from prgflow.errors import DeployError
from prgflow.models.layers import RegressionHead

EPS = 1e-3  # PRGFlowNet._standardise: x / (std + 1e-3)

# Where each block kind's increment goes in w = [a, tx, ty, 1] (the rows of deploy_block; None: a zero row).
# The first block composes onto the identity; a one-block stack writes [s, tx, ty] itself.
_FIRST = {"T": (None, 0, 1, None), "S": (0, None, None, None), "PS": (0, 1, 2, None)}
_ONLY = {"T": (None, 0, 1), "S": (0, None, None), "PS": (0, 1, 2)}
_LATER = {
    "T": (None, 0, 1, None),  # w + [0, dx, dy, 0]
    "S": (0, 0, 0, None),  # w * (1 + [ds, ds, ds, 0])
    "PS": (0, 0, 0, None, None, 1, 2, None),  # w * (1 + [ds, ds, ds, 0]) + [0, dx, dy, 0]
}
IDENTITY = (1.0, 0.0, 0.0, 1.0)


def sampling_basis(size: int, crop_ratio: float) -> torch.Tensor:
    """``G`` ``[4, 2 size]``: ``[1, tx/a, ty/a, 1/a] @ G`` is ``[p^y_0 .. p^y_N-1, p^x_0 .. p^x_N-1]``.

    Convention: ``p_i = c_i / a + N/2 - 1/2 - N t / (2 r a)`` is the source coordinate of
    output pixel ``i`` under ``H^-1`` along one axis, in source pixels (0 at the first
    pixel's centre; ``c_i = i + 1/2 - N/2``; ``t`` in crop units, ``r`` the crop ratio;
    ``align_corners=False``). A basis of ``2 N`` columns, not of the ``2 N^2`` weights:
    the weights are ``p_i - j`` by broadcasting, and the graph carries 1 KB of constants,
    not 0.4 MB that every call would read again (8 % of the small model's time in a probe).
    """
    n = size
    c = torch.arange(n, dtype=torch.float64) + 0.5 - n / 2
    g = torch.zeros(4, 2, n, dtype=torch.float64)  # rows: coefficients of 1, tx/a, ty/a, 1/a; then y, x
    g[0] = n / 2 - 0.5
    g[2, 0] = g[1, 1] = -n / (2.0 * crop_ratio)
    g[3] = c
    return g.reshape(4, 2 * n).float()


def standardise(x: torch.Tensor, dims: tuple[int, ...], n: int) -> torch.Tensor:
    """``(x - mean) / (std + 1e-3) / sqrt(n - 1)`` over ``dims`` (``n`` values, unbiased std as ``torch.std``).

    That is ``(x - m) / (||x - m|| + 1e-3 sqrt(n - 1))``: the network's standardisation
    divided by ``sqrt(n - 1)``, which :func:`deploy_block` multiplies back into each block's
    first convolution (one node fewer a block). Two passes (the centred values are squared,
    not ``E[x^2] - m^2``: a flat patch would lose its variance to rounding), and the norm as
    ``Mul`` + ``ReduceSum`` + ``Sqrt``: ONNX Runtime's ``ReduceL2`` took 2.5 times as long.
    """
    centred = x - x.mean(dim=dims, keepdim=True)
    norm = torch.sqrt((centred * centred).sum(dim=dims, keepdim=True))
    return centred / (norm + EPS * math.sqrt(n - 1))


def deploy_block(block: nn.Module, rows: tuple[int | None, ...], input_gain: float) -> nn.Module:
    """A copy of ``block`` for the lean graph: its input ``input_gain`` times smaller, its output in ``rows``.

    The first convolution (every block starts with ``conv_bn_relu``; bias-free, zero padding)
    gets ``input_gain`` times its weights; the head's last layer outputs ``rows``: row ``r``
    is the old output ``rows[r]``, None a zero row (the copied numbers are exact).
    """
    block = copy.deepcopy(block)
    heads = [m for m in block.modules() if isinstance(m, RegressionHead)]
    first = block[0][0] if isinstance(block, nn.Sequential) and isinstance(block[0], nn.Sequential) else None
    if len(heads) != 1 or block[-1] is not heads[0] or not isinstance(first, nn.Conv2d) or first.bias is not None:
        raise DeployError("the lean graph needs blocks that start with conv_bn_relu and end with their RegressionHead; "
                          "export with lean=False")
    with torch.no_grad():
        first.weight.mul_(input_gain)
    fc2 = heads[0].fc2
    pick = torch.zeros(len(rows), fc2.out_features)
    for r, k in enumerate(rows):
        if k is not None:
            pick[r, k] = 1.0
    new = nn.Linear(fc2.in_features, len(rows))
    with torch.no_grad():
        new.weight.copy_(pick @ fc2.weight)
        new.bias.copy_(pick @ fc2.bias)
    heads[0].fc2 = new  # the name stays ``fc2`` (QuantConfig.float_head finds it by it)
    return block


class LeanDeployNet(nn.Module):
    """``PRGFlowNet`` (T/S/PS blocks) as few ONNX nodes; returns the last block's ``[B, 3]``.

    Tests and every export check it against the network's own forward.
    """

    def __init__(self, net: nn.Module) -> None:
        super().__init__()
        kinds = tuple(getattr(net, "kinds", ()))
        if not kinds or any(k not in SEPARABLE_KINDS for k in kinds):
            raise DeployError(f"the lean graph needs T/S/PS blocks only, this stack has {kinds}; export with warp='gridsample'")
        self.kinds = kinds
        self.c = int(net.in_channels)
        self.ic = bool(net.inverse_compositional)
        self.resolution = int(getattr(net, "resolution", PATCH_SIZE))
        layouts = [_ONLY] if len(kinds) == 1 else [_FIRST] + [_LATER] * (len(kinds) - 1)
        gain = math.sqrt(self.c * self.resolution ** 2 - 1)  # undoes standardise's 1 / sqrt(n - 1)
        self.blocks = nn.ModuleList(deploy_block(b, rows[kind], gain) for kind, b, rows in zip(kinds, net.blocks, layouts))
        self.register_buffer("basis", sampling_basis(self.resolution, float(net.crop_ratio)), persistent=False)
        self.register_buffer("pixels", torch.arange(self.resolution, dtype=torch.float32), persistent=False)
        self.register_buffer("identity", torch.tensor(IDENTITY), persistent=False)
        self.register_buffer("unit_scale", torch.tensor([1.0, 0.0, 0.0]), persistent=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        c, r = self.c, self.resolution  # python ints: no Shape nodes in the graph
        if r != PATCH_SIZE:
            x = torch.nn.functional.avg_pool2d(x, PATCH_SIZE // r)  # as PRGFlowNet.forward
        # both patches in one pass: per channel when grey, else over [B, 2, C*r*r]
        if c == 1:
            both = standardise(x, (2, 3), r * r)
        else:
            both = standardise(x.reshape(-1, 2, c * r * r), (2,), c * r * r).reshape(-1, 2 * c, r, r)
        # Split, not two slices: OpenVINO runs a channel Slice, and the Concat after it, with reference kernels
        # (180 of 830 us a call of the small model in a probe; the same in ONNX Runtime either way)
        p1, p2 = x.split(c, dim=1)[0], both.split(c, dim=1)[1]
        w = None  # [a, tx, ty, 1]; None = the identity
        scaled = False  # whether a zoom block has run (a == 1 exactly before that)
        for k, (kind, block) in enumerate(zip(self.kinds, self.blocks)):
            if k == 0 or not self.ic:
                inp = both
            else:
                warped = self._warp(p1, w if not scaled else w / w[:, :1])
                inp = torch.cat([standardise(warped, (1, 2, 3), c * r * r), p2], dim=1)
            d = block(inp)
            if len(self.kinds) == 1:
                return d
            if w is None:
                w = d + self.identity
            elif kind == "T":
                w = w + d
            elif kind == "S":
                w = w * (d + 1.0)
            else:  # PS: zoom, then the shift on top (dH = [[s, 0, dx], [0, s, dy]])
                zoom, shift = d.split(4, dim=1)
                w = w * (zoom + 1.0) + shift
            scaled = scaled or kind != "T"
        return w[:, :3] - self.unit_scale  # [a - 1, tx, ty]

    def _warp(self, p1: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
        """``W_y @ P1 @ W_x^T`` from ``v = [1, tx/a, ty/a, 1/a]`` ``[B, 4]``; ``p1`` ``[B, C, N, N]``."""
        n = self.resolution
        d = (v @ self.basis).reshape(-1, 2, n, 1) - self.pixels  # [B, 2, N, N]: p_i - j, W_y's and W_x's [i, j]
        wy, wx = _Hat.apply(d).split(1, dim=1)  # [B, 1, N, N] each: broadcast over the channels
        return wy @ p1 @ wx.transpose(-1, -2)  # ONNX Runtime fuses the Transpose into the MatMul


class _Hat(torch.autograd.Function):
    """``max(0, 1 - |d|)``, exported as two nodes: ``HardSigmoid(Abs(d), alpha=-1, beta=1)``.

    ``HardSigmoid(y) = max(0, min(1, alpha y + beta))`` is ``max(0, 1 - y)`` for ``y >= 0``
    (the ``min`` never binds): the same float numbers as ``relu(1 - y)`` in one pass over
    the ``[B, 2, N, N]`` weights instead of two. Exporters that ignore ``symbolic`` (the dynamo
    one) trace ``forward``: three nodes, the same numbers.
    """

    @staticmethod
    def forward(ctx, d: torch.Tensor) -> torch.Tensor:  # noqa: D102 - see the class
        return torch.relu(1.0 - torch.abs(d))

    @staticmethod
    def symbolic(g, d):  # noqa: D102 - the TorchScript exporter's hook
        return g.op("HardSigmoid", g.op("Abs", d), alpha_f=-1.0, beta_f=1.0)
