"""The embedded corpus: real photographs shipped inside this package.

No download ever happens and no other package is needed: the files in
``prgflow/data/photos/`` are byte-identical copies of sample images that
scikit-image, scikit-learn and matplotlib ship, so pairs cut from them are the
same as when they were read from those packages.  ``photos/LICENSES.md`` gives
each image's origin and licence.  The train/test split is fixed here so that
test photographs are never trained on.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

from prgflow.errors import DataError

PHOTO_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "photos")
SPLITS = ("train", "test", "all")


@dataclass(frozen=True)
class EmbeddedPhoto:
    name: str
    origin: str  # the package it was copied from: "skimage" | "sklearn" | "matplotlib" (see photos/LICENSES.md)
    filename: str  # inside PHOTO_DIR
    split: str  # "train" | "test"

    @property
    def path(self) -> str:
        return os.path.join(PHOTO_DIR, self.filename)


# Natural photographs only (test patterns, binary masks and logos are left out).
# motorcycle_left/right are a stereo pair: both sit in the same split.
EMBEDDED_PHOTOS: tuple[EmbeddedPhoto, ...] = (
    EmbeddedPhoto("astronaut", "skimage", "astronaut.png", "train"),
    EmbeddedPhoto("brick", "skimage", "brick.png", "train"),
    EmbeddedPhoto("camera", "skimage", "camera.png", "train"),
    EmbeddedPhoto("coins", "skimage", "coins.png", "train"),
    EmbeddedPhoto("grass", "skimage", "grass.png", "train"),
    EmbeddedPhoto("hubble_deep_field", "skimage", "hubble_deep_field.jpg", "train"),
    EmbeddedPhoto("ihc", "skimage", "ihc.png", "train"),
    EmbeddedPhoto("moon", "skimage", "moon.png", "train"),
    EmbeddedPhoto("motorcycle_left", "skimage", "motorcycle_left.png", "train"),
    EmbeddedPhoto("motorcycle_right", "skimage", "motorcycle_right.png", "train"),
    EmbeddedPhoto("clock_motion", "skimage", "clock_motion.png", "train"),
    EmbeddedPhoto("page", "skimage", "page.png", "train"),
    EmbeddedPhoto("color", "skimage", "color.png", "train"),
    EmbeddedPhoto("china", "sklearn", "china.jpg", "train"),
    EmbeddedPhoto("flower", "sklearn", "flower.jpg", "train"),
    EmbeddedPhoto("chelsea", "skimage", "chelsea.png", "test"),
    EmbeddedPhoto("coffee", "skimage", "coffee.png", "test"),
    EmbeddedPhoto("rocket", "skimage", "rocket.jpg", "test"),
    EmbeddedPhoto("gravel", "skimage", "gravel.png", "test"),
    EmbeddedPhoto("text", "skimage", "text.png", "test"),
    EmbeddedPhoto("grace_hopper", "matplotlib", "grace_hopper.jpg", "test"),
)


def embedded_photo_paths(split: str = "train") -> list[tuple[str, str]]:
    """``[(name, path)]`` of the embedded photographs of ``split`` ("train", "test", "all")."""
    if split not in SPLITS:
        raise DataError(f"embedded split must be 'train', 'test' or 'all', not {split!r}")
    return [(p.name, p.path) for p in EMBEDDED_PHOTOS if split == "all" or p.split == split]
