"""ResNet block (paper Fig. 2b, after He et al.): a stride-2 stem, then basic
residual units whose first convolution takes the stride."""

import torch
from torch import nn

from prgflow.models.blocks.registry import BLOCKS, FINAL_SPATIAL, STAGE_MULTIPLIERS
from prgflow.models.layers import RegressionHead, conv_bn_relu


class BasicResidual(nn.Module):
    def __init__(self, c_in: int, c_out: int, stride: int) -> None:
        super().__init__()
        self.conv1 = conv_bn_relu(c_in, c_out, 3, stride=stride)
        self.conv2 = conv_bn_relu(c_out, c_out, 3, relu=False)
        self.skip = (
            nn.Identity() if stride == 1 and c_in == c_out else conv_bn_relu(c_in, c_out, 1, stride=stride, relu=False)
        )
        self.act = nn.ReLU(inplace=True)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.act(self.conv2(self.conv1(x)) + self.skip(x))


@BLOCKS.register("resnet")
def resnet_block(
    c_in: int, n_out: int, width: int, hidden: int, stages: tuple[int, ...] = STAGE_MULTIPLIERS
) -> nn.Module:
    layers: list[nn.Module] = [conv_bn_relu(c_in, width, 3, stride=2)]
    c = width
    for mult in stages[1:]:
        layers.append(BasicResidual(c, width * mult, stride=2))
        c = width * mult
    return nn.Sequential(*layers, RegressionHead(c, FINAL_SPATIAL, hidden, n_out))
