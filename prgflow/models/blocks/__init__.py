"""One file per architecture block (paper Fig. 2), each registered in ``BLOCKS``.

Every block maps a ``[B, c_in, 128, 128]`` stack to ``[B, n_out]`` increments.
The paper's changes to the original architectures are applied throughout: no
max-pooling (the previous convolution takes the stride instead) and a fixed
sub-sampling rate (stride 2 at every stage: 128 -> 64 -> 32 -> 16 -> 8 -> 4).
A block factory has the signature ``(c_in, n_out, width, hidden) -> nn.Module``;
``width`` is the channel count of the first stage, ``hidden`` the FC width.
"""

from prgflow.models.blocks.registry import BLOCKS, BlockFactory
from prgflow.models.blocks import mobilenet, resnet, shufflenet, squeezenet, vanilla  # noqa: F401  (register)

__all__ = ["BLOCKS", "BlockFactory"]
