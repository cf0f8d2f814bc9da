"""SqueezeNet block (paper Fig. 2c, after Iandola et al.): fire modules
(1x1 squeeze, then parallel 1x1 and 3x3 expands, concatenated).

The paper replaces each max-pool by a stride "in the previous convolutional
block": here the fire module's expand convolutions take it.  (Until this was
changed the 1x1 squeeze took it: a strided 1x1 convolution after the stride-2
stem reads every fourth input row and column and nothing between, so about
half the input pixels never reached the block's output; tests/test_models.py
checks every block sees every pixel.  SqueezeNet4 small did not learn with
our recipe before or after the change: docs/results/not_shipped/.)"""

import torch
from torch import nn

from prgflow.models.blocks.registry import BLOCKS, FINAL_SPATIAL, STAGE_MULTIPLIERS
from prgflow.models.layers import RegressionHead, conv_bn_relu


class Fire(nn.Module):
    def __init__(self, c_in: int, c_out: int, stride: int) -> None:
        super().__init__()
        squeeze = max(4, c_out // 4)
        self.squeeze = conv_bn_relu(c_in, squeeze, 1)
        self.expand1 = conv_bn_relu(squeeze, c_out // 2, 1, stride=stride)
        self.expand3 = conv_bn_relu(squeeze, c_out - c_out // 2, 3, stride=stride)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        s = self.squeeze(x)
        return torch.cat([self.expand1(s), self.expand3(s)], dim=1)


@BLOCKS.register("squeezenet")
def squeezenet_block(
    c_in: int, n_out: int, width: int, hidden: int, stages: tuple[int, ...] = STAGE_MULTIPLIERS
) -> nn.Module:
    layers: list[nn.Module] = [conv_bn_relu(c_in, width, 3, stride=2)]
    c = width
    for mult in stages[1:]:
        layers += [Fire(c, width * mult, stride=2), Fire(width * mult, width * mult, stride=1)]
        c = width * mult
    return nn.Sequential(*layers, RegressionHead(c, FINAL_SPATIAL, hidden, n_out))
