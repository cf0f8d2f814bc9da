"""VanillaNet block (paper Fig. 2a, after VGG): plain 3x3 conv-BN-ReLU stages."""

from torch import nn

from prgflow.models.blocks.registry import BLOCKS, FINAL_SPATIAL, STAGE_MULTIPLIERS
from prgflow.models.layers import RegressionHead, conv_bn_relu


@BLOCKS.register("vanilla")
def vanilla_block(
    c_in: int, n_out: int, width: int, hidden: int, stages: tuple[int, ...] = STAGE_MULTIPLIERS
) -> nn.Module:
    layers, c = [], c_in
    for mult in stages:
        layers.append(conv_bn_relu(c, width * mult, 3, stride=2))  # stride replaces max-pooling
        c = width * mult
    return nn.Sequential(*layers, RegressionHead(c, FINAL_SPATIAL, hidden, n_out))
