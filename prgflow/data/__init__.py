"""Image sources, pair synthesis, augmentation, frozen evaluation sets, training stream."""

from prgflow.data.augment import AugmentConfig, augment
from prgflow.data.frozen import ALL_SET_NAMES, SET_NAMES, FrozenSet, frozen_set, standard_sets
from prgflow.data.pairs import GAMMAS, PATCH_RATIO, PairConfig, resolve_gamma, sample_pair, stack_pair, synthesize_pair, to_grey
from prgflow.data.sources import build_source, read_image_rgb

__all__ = [
    "GAMMAS",
    "PATCH_RATIO",
    "ALL_SET_NAMES",
    "SET_NAMES",
    "AugmentConfig",
    "FrozenSet",
    "PairConfig",
    "augment",
    "build_source",
    "frozen_set",
    "read_image_rgb",
    "resolve_gamma",
    "sample_pair",
    "stack_pair",
    "standard_sets",
    "synthesize_pair",
    "to_grey",
]
