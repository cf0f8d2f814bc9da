"""The block registry (kept apart so block files can import it without cycles)."""

from typing import Callable

from torch import nn

from prgflow.registry import Registry

BlockFactory = Callable[[int, int, int, int], nn.Module]
BLOCKS: Registry[BlockFactory] = Registry("architecture block")

# stage widths as multiples of ``width`` (5 stride-2 stages: 128 px -> 4 px)
STAGE_MULTIPLIERS = (1, 2, 4, 8, 8)
FINAL_SPATIAL = 4
