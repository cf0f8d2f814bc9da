"""MobileNet block (paper Fig. 2d, after Howard et al.): depthwise 3x3 (taking
the stride) + pointwise 1x1 separable convolutions."""

from torch import nn

from prgflow.models.blocks.registry import BLOCKS, FINAL_SPATIAL, STAGE_MULTIPLIERS
from prgflow.models.layers import RegressionHead, conv_bn_relu


def separable(c_in: int, c_out: int, stride: int) -> nn.Sequential:
    return nn.Sequential(conv_bn_relu(c_in, c_in, 3, stride=stride, groups=c_in), conv_bn_relu(c_in, c_out, 1))


@BLOCKS.register("mobilenet")
def mobilenet_block(
    c_in: int, n_out: int, width: int, hidden: int, stages: tuple[int, ...] = STAGE_MULTIPLIERS
) -> nn.Module:
    layers: list[nn.Module] = [conv_bn_relu(c_in, width, 3, stride=2)]
    c = width
    for mult in stages[1:]:
        layers += [separable(c, width * mult, 2), separable(width * mult, width * mult, 1)]
        c = width * mult
    return nn.Sequential(*layers, RegressionHead(c, FINAL_SPATIAL, hidden, n_out))
