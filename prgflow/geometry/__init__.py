"""Warp geometry: families, normalised/pixel coordinates, differentiable warp. Pure, no I/O.

Families and coordinates work on NumPy arrays without importing torch;
``warp_image`` (torch's ``grid_sample``) loads torch when it is first asked for.
"""

from prgflow.geometry.coords import (
    apply_homogeneous,
    normalised_to_pixel,
    pixel_to_normalised,
    warp_normalised_to_pixel,
    warp_pixel_to_normalised,
)
from prgflow.geometry.warps import WARPS, WarpFamily, compose_matrices, get_warp, normalise_matrix, rescale_normalised

__all__ = [
    "WARPS",
    "WarpFamily",
    "apply_homogeneous",
    "compose_matrices",
    "get_warp",
    "normalise_matrix",
    "normalised_to_pixel",
    "pixel_to_normalised",
    "rescale_normalised",
    "warp_image",
    "warp_normalised_to_pixel",
    "warp_pixel_to_normalised",
]


def __getattr__(name: str):
    if name == "warp_image":  # lazy: importing prgflow.geometry must not load torch
        from prgflow.geometry.image_warp import warp_image

        return warp_image
    raise AttributeError(f"module 'prgflow.geometry' has no attribute {name!r}")
