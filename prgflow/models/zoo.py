"""The model registry: ``create_model(arch, size, warps)``, ``list_models()``.

Names read like the paper: ``resnet4-t2s2-large`` is ResNet_4 with the
``Tx2,Sx2`` warp configuration under the large (<= 8.3 MB) budget.
A ``-half`` suffix (``vanilla4-t2s2-small-half``) is our SWAP variant, not the
paper's: the network averages each 128 px patch down to 64 px (2 x 2 boxes)
first, and every block and every warp between blocks works at 64 px, with one
stride-2 stage fewer.  The input and the outputs are unchanged (128 px patches,
crop-normalised ``[s, tx, ty]``); it costs a third to a half of the FLOPs.
``ressqueezenet`` uses a ResNet block for scale and a SqueezeNet block for
translation (paper Table "DiffLossFunc"); a PS block then has both, side by side.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import torch
from torch import nn

from prgflow.models.blocks import BLOCKS
from prgflow.models.blocks.registry import stage_multipliers
from prgflow.models.budget import Widths, budget_params, count_params, solve_widths
from prgflow.models.stack import PRGFlowNet
from prgflow.models.warpconfig import BLOCK_KINDS, canonical_warps, parse_warps, short_warps
from prgflow.errors import ConfigError

ARCHS = ("vanilla", "resnet", "squeezenet", "mobilenet", "shufflenet", "ressqueezenet")
ARCH_DISPLAY = {
    "vanilla": "VanillaNet",
    "resnet": "ResNet",
    "squeezenet": "SqueezeNet",
    "mobilenet": "MobileNet",
    "shufflenet": "ShuffleNet",
    "ressqueezenet": "ResSqueezeNet",
}


class SplitBlock(nn.Module):
    """Two sub-blocks predicting disjoint components, concatenated (ResSqueezeNet PS)."""

    def __init__(self, scale_block: nn.Module, trans_block: nn.Module) -> None:
        super().__init__()
        self.scale_block = scale_block
        self.trans_block = trans_block

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.cat([self.scale_block(x), self.trans_block(x)], dim=1)


PATCH_PX = 128  # the network's input patches (paper Sec. III)
RESOLUTIONS = {128: "", 64: "-half"}  # working resolution of the blocks -> name suffix


def _make_block(arch: str, kind: str, c_in: int, width: int, hidden: int, stages: tuple[int, ...]) -> nn.Module:
    n = BLOCK_KINDS[kind].n_params
    if arch != "ressqueezenet":
        return BLOCKS.get(arch)(c_in, n, width, hidden, stages)
    if kind in ("S", "Y"):
        return BLOCKS.get("resnet")(c_in, n, width, hidden, stages)
    if kind == "T":
        return BLOCKS.get("squeezenet")(c_in, n, width, hidden, stages)
    return SplitBlock(BLOCKS.get("resnet")(c_in, 1, width, hidden, stages),
                      BLOCKS.get("squeezenet")(c_in, 2, width, hidden, stages))


def check_resolution(resolution: int) -> int:
    if resolution not in RESOLUTIONS:
        raise ConfigError(f"working resolution must be one of {sorted(RESOLUTIONS)} px, not {resolution!r}")
    return int(resolution)


def build_model(
    arch: str, kinds: tuple[str, ...], in_channels: int, widths: Widths, inverse_compositional: bool = True,
    resolution: int = PATCH_PX,
) -> PRGFlowNet:
    stages = stage_multipliers(check_resolution(resolution))
    blocks = [_make_block(arch, k, 2 * in_channels, widths.width, widths.hidden, stages) for k in kinds]
    return PRGFlowNet(blocks, kinds, in_channels, inverse_compositional=inverse_compositional, resolution=resolution)


# The -half variants (ours) take the widest channel count that is a multiple of 8 (then of 4) and still fits
# with an FC layer of at least HALF_FIT_HIDDEN units: channel counts that fill whole AVX-512 registers ran
# faster than the plain rule's width 7 in a probe on one core (VanillaNet4 small-half). The paper's networks keep the
# plain rule (widest width at the default FC width), so their widths stay those of the paper's budget.
HALF_WIDTH_MULTIPLES = (8, 4)
HALF_FIT_HIDDEN = 16


@lru_cache(maxsize=256)
def model_widths(arch: str, size: str, warps: str, in_channels: int, resolution: int = PATCH_PX) -> Widths:
    # the search builds (randomly initialised) candidates; fork_rng leaves the global RNG as it was, so a
    # seeded model's initial weights do not depend on whether this cache was already warm in the process
    with torch.random.fork_rng(devices=[]):
        return _search_widths(arch, size, warps, in_channels, resolution)


def _search_widths(arch: str, size: str, warps: str, in_channels: int, resolution: int) -> Widths:
    kinds = parse_warps(warps)

    def build(w: int, h: int) -> nn.Module:
        return build_model(arch, kinds, in_channels, Widths(w, h), resolution=resolution)

    if resolution != PATCH_PX:
        for multiple in HALF_WIDTH_MULTIPLES:
            try:
                return solve_widths(build, size, multiple=multiple, fit_hidden=HALF_FIT_HIDDEN)
            except ConfigError:
                continue
    return solve_widths(build, size)


def create_model(
    arch: str,
    size: str = "large",
    warps: str = "Tx2,Sx2",
    in_channels: int = 1,
    inverse_compositional: bool = True,
    widths: Widths | None = None,
    resolution: int = PATCH_PX,
) -> PRGFlowNet:
    """A PRGFlow network filling the ``size`` budget (or with explicit ``widths``).

    ``resolution``: the blocks' working resolution, 128 px (the paper) or 64 px (``-half``).
    """
    if arch not in ARCHS:
        raise ConfigError(f"unknown architecture {arch!r}; choose one of {ARCHS}")
    if in_channels not in (1, 3):
        raise ConfigError(f"in_channels must be 1 (grey) or 3 (RGB), not {in_channels}")
    budget_params(size)
    check_resolution(resolution)
    kinds = parse_warps(warps)
    w = widths or model_widths(arch, size, canonical_warps(warps), in_channels, resolution)
    model = build_model(arch, kinds, in_channels, w, inverse_compositional, resolution)
    model.spec = ModelSpec(arch, size, canonical_warps(warps), in_channels, inverse_compositional, w,  # type: ignore[attr-defined]
                           resolution)
    return model


@dataclass(frozen=True)
class ModelSpec:
    arch: str
    size: str
    warps: str
    in_channels: int = 1
    inverse_compositional: bool = True
    widths: Widths | None = None
    resolution: int = PATCH_PX

    @property
    def name(self) -> str:
        n = len(parse_warps(self.warps))
        ic = "" if self.inverse_compositional else "-rawstack"
        rgb = "-rgb" if self.in_channels == 3 else ""
        return f"{self.arch}{n}-{short_warps(self.warps)}-{self.size}{rgb}{ic}{RESOLUTIONS[self.resolution]}"

    @property
    def display(self) -> str:
        half = f", {self.resolution} px" if self.resolution != PATCH_PX else ""
        return f"{ARCH_DISPLAY[self.arch]}{len(parse_warps(self.warps))} ({self.warps}) {self.size}{half}"


# The networks of the paper's tables (DiffWarping, DiffArchLarge/Small, DiffLossFunc).
PAPER_WARPS = ("PSx1", "PSx2", "Sx1,Tx1", "Tx1,Sx1", "PSx4", "Sx2,Tx2", "Tx2,Sx2")
REGISTERED: tuple[ModelSpec, ...] = (
    *(ModelSpec("vanilla", "large", w) for w in PAPER_WARPS),
    *(ModelSpec(a, "large", "Tx2,Sx2") for a in ARCHS[1:5]),
    *(ModelSpec(a, "small", "Tx2,Sx2") for a in ARCHS[:5]),
    ModelSpec("ressqueezenet", "large", "PSx1"),
    # our half-resolution SWAP variants (not in the paper): the small budget at a third to a half of the FLOPs
    *(ModelSpec(a, "small", "Tx2,Sx2", resolution=64) for a in ARCHS[:5]),
    ModelSpec("vanilla", "small", "PSx1", resolution=64),
)


def list_models(pattern: str = "*") -> list[str]:
    import fnmatch

    return [s.name for s in REGISTERED if fnmatch.fnmatch(s.name, pattern)]


def spec_from_name(name: str) -> ModelSpec:
    for s in REGISTERED:
        if s.name == name:
            return s
    # parse arch<N>-<warps>-<size>[-rgb][-rawstack][-half]
    parts = name.split("-")
    try:
        arch = parts[0].rstrip("0123456789")
        warps = canonical_warps(parts[1].upper())
        size = parts[2]
        spec = ModelSpec(arch, size, warps, 3 if "rgb" in parts[3:] else 1, "rawstack" not in parts[3:],
                         resolution=64 if "half" in parts[3:] else PATCH_PX)
        if arch in ARCHS and size in ("large", "small"):
            return spec
    except (IndexError, ConfigError):
        pass
    raise ConfigError(f"unknown model name {name!r}; registered: {', '.join(list_models())}")


def create_model_from_spec(spec: ModelSpec) -> PRGFlowNet:
    return create_model(spec.arch, spec.size, spec.warps, spec.in_channels, spec.inverse_compositional, spec.widths,
                        spec.resolution)


__all__ = ["ARCHS", "ModelSpec", "create_model", "create_model_from_spec", "list_models", "spec_from_name", "count_params"]
