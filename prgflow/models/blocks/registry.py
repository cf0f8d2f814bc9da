"""The block registry (kept apart so block files can import it without cycles)."""

from typing import Callable

from torch import nn

from prgflow.errors import ConfigError
from prgflow.registry import Registry

# (c_in, n_out, width, hidden, stages) -> block
BlockFactory = Callable[..., nn.Module]
BLOCKS: Registry[BlockFactory] = Registry("architecture block")

# stage widths as multiples of ``width`` (5 stride-2 stages: 128 px -> 4 px)
STAGE_MULTIPLIERS = (1, 2, 4, 8, 8)
FINAL_SPATIAL = 4


def stage_multipliers(resolution: int) -> tuple[int, ...]:
    """The stages a block needs to bring a ``resolution`` px input down to ``FINAL_SPATIAL`` px.

    128 px (the paper's patches): all five stages; 64 px (the half-resolution
    variant): the first four.
    """
    n, size = 0, resolution
    while size > FINAL_SPATIAL and size % 2 == 0:
        size //= 2
        n += 1
    if size != FINAL_SPATIAL or not 1 <= n <= len(STAGE_MULTIPLIERS):
        raise ConfigError(f"a block input of {resolution} px cannot be halved down to {FINAL_SPATIAL} px in "
                         f"at most {len(STAGE_MULTIPLIERS)} stages")
    return STAGE_MULTIPLIERS[:n]
