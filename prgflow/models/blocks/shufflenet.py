"""ShuffleNet block (paper Fig. 2e, after Zhang et al.): grouped 1x1
convolutions, a channel shuffle, and a depthwise 3x3 that takes the stride; the
stride-2 unit concatenates a depthwise-strided, grouped-1x1 shortcut
(no pooling)."""

import torch
from torch import nn

from prgflow.models.blocks.registry import BLOCKS, FINAL_SPATIAL, STAGE_MULTIPLIERS
from prgflow.models.layers import RegressionHead, conv_bn_relu

GROUPS = 4


def channel_shuffle(x: torch.Tensor, groups: int) -> torch.Tensor:
    b, c, h, w = x.shape
    return x.reshape(b, groups, c // groups, h, w).transpose(1, 2).reshape(b, c, h, w)


class ShuffleUnit(nn.Module):
    def __init__(self, c_in: int, c_out: int, stride: int) -> None:
        super().__init__()
        self.stride = stride
        branch_out = c_out // 2 if stride == 2 else c_out
        mid = max(GROUPS, (branch_out // 4) // GROUPS * GROUPS)
        g_in = GROUPS if c_in % GROUPS == 0 else 1
        self.reduce = conv_bn_relu(c_in, mid, 1, groups=g_in)
        self.depthwise = conv_bn_relu(mid, mid, 3, stride=stride, groups=mid, relu=False)
        self.expand = conv_bn_relu(mid, branch_out, 1, groups=GROUPS if branch_out % GROUPS == 0 else 1, relu=False)
        self.shortcut = (
            nn.Sequential(
                conv_bn_relu(c_in, c_in, 3, stride=2, groups=c_in, relu=False),
                conv_bn_relu(c_in, c_out - branch_out, 1, groups=GROUPS if c_in % GROUPS == 0 and (c_out - branch_out) % GROUPS == 0 else 1, relu=False),
            )
            if stride == 2
            else nn.Identity()
        )
        self.act = nn.ReLU(inplace=True)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.expand(self.depthwise(channel_shuffle(self.reduce(x), self.reduce[0].groups)))
        if self.stride == 2:
            return self.act(torch.cat([self.shortcut(x), y], dim=1))
        return self.act(x + y)


@BLOCKS.register("shufflenet")
def shufflenet_block(
    c_in: int, n_out: int, width: int, hidden: int, stages: tuple[int, ...] = STAGE_MULTIPLIERS
) -> nn.Module:
    width = max(GROUPS, width // GROUPS * GROUPS)
    layers: list[nn.Module] = [conv_bn_relu(c_in, width, 3, stride=2)]
    c = width
    for mult in stages[1:]:
        layers += [ShuffleUnit(c, width * mult, 2), ShuffleUnit(width * mult, width * mult, 1)]
        c = width * mult
    return nn.Sequential(*layers, RegressionHead(c, FINAL_SPATIAL, hidden, n_out))
