"""Losses: supervised L2 on h, photometric distances, input transforms, the
shorthand parser, the self-supervised warp loss and the compression losses."""

from prgflow.losses.compression import ProjectionWeights, distillation_loss, projection_loss
from prgflow.losses.photometric import (
    DISTANCES,
    SSIM,
    Charbonnier,
    L1,
    Robust,
    charbonnier_distance,
    l1_distance,
    masked_mean,
    robust_distance,
    ssim_distance,
    ssim_map,
)
from prgflow.losses.robust import AdaptiveRobust, alpha_from_latent, rho_exact, rho_safe
from prgflow.losses.selfsupervised import SelfSupervisedLoss, patch_warp_matrix, warp_patch
from prgflow.losses.shorthand import LossSpecError, PhotometricLoss, parse_loss
from prgflow.losses.training_hook import build_training_loss
from prgflow.losses.supervised import l2_norm_loss, supervised_loss
from prgflow.losses.transforms import TRANSFORMS, cornerness, grey, harris_response, high_pass, shi_tomasi_response

__all__ = [
    "DISTANCES",
    "L1",
    "SSIM",
    "TRANSFORMS",
    "AdaptiveRobust",
    "Charbonnier",
    "LossSpecError",
    "PhotometricLoss",
    "ProjectionWeights",
    "Robust",
    "SelfSupervisedLoss",
    "alpha_from_latent",
    "build_training_loss",
    "charbonnier_distance",
    "cornerness",
    "distillation_loss",
    "grey",
    "harris_response",
    "high_pass",
    "l1_distance",
    "l2_norm_loss",
    "masked_mean",
    "parse_loss",
    "patch_warp_matrix",
    "projection_loss",
    "rho_exact",
    "rho_safe",
    "robust_distance",
    "shi_tomasi_response",
    "ssim_distance",
    "ssim_map",
    "supervised_loss",
    "warp_patch",
]
