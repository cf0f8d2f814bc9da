"""The few layers the blocks need (no torchvision): conv-BN-ReLU, heads."""

from __future__ import annotations

import torch
from torch import nn


def conv_bn_relu(c_in: int, c_out: int, k: int = 3, stride: int = 1, groups: int = 1, relu: bool = True) -> nn.Sequential:
    layers: list[nn.Module] = [
        nn.Conv2d(c_in, c_out, k, stride=stride, padding=k // 2, groups=groups, bias=False),
        nn.BatchNorm2d(c_out),
    ]
    if relu:
        layers.append(nn.ReLU(inplace=True))
    return nn.Sequential(*layers)


class RegressionHead(nn.Module):
    """Flatten the final ``S x S`` feature map -> FC(hidden) -> FC(n_out).

    The last layer starts at zero (IC-STN): every block predicts the identity
    increment at initialisation, so the stack starts at the identity warp.
    The hidden activation is a leaky ReLU: with a plain ReLU, the zero-initialised
    output layer lets Adam drive every hidden unit negative before any gradient
    reaches it through the output, and the block never learns (seen here: 99.98 %
    dead units in the translation blocks of a ResNet4 after 2,900 steps).
    """

    def __init__(self, c_in: int, spatial: int, hidden: int, n_out: int) -> None:
        super().__init__()
        self.fc1 = nn.Linear(c_in * spatial * spatial, hidden)
        self.act = nn.LeakyReLU(0.1, inplace=True)
        self.fc2 = nn.Linear(hidden, n_out)
        nn.init.zeros_(self.fc2.weight)
        nn.init.zeros_(self.fc2.bias)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.fc2(self.act(self.fc1(torch.flatten(x, 1))))
