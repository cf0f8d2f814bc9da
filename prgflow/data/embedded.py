"""The embedded corpus: real photographs shipped inside installed packages.

No download ever happens: every image is a file inside scikit-image,
scikit-learn or matplotlib.  The train/test split is fixed here (and in
``docs/data.md``) so that test photographs are never trained on.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

from prgflow.errors import DataError


@dataclass(frozen=True)
class EmbeddedPhoto:
    name: str
    package: str  # "skimage" | "sklearn" | "matplotlib"
    filename: str
    split: str  # "train" | "test"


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


def _package_dir(package: str) -> str:
    if package == "skimage":
        import skimage

        return os.path.join(os.path.dirname(skimage.__file__), "data")
    if package == "sklearn":
        import sklearn

        return os.path.join(os.path.dirname(sklearn.__file__), "datasets", "images")
    if package == "matplotlib":
        import matplotlib

        return os.path.join(matplotlib.get_data_path(), "sample_data")
    raise DataError(f"unknown package {package!r} for an embedded photo")


def embedded_photo_paths(split: str = "train") -> list[tuple[str, str]]:
    """``[(name, path)]`` of the embedded photographs of ``split`` ("train", "test", "all")."""
    if split not in ("train", "test", "all"):
        raise DataError(f"embedded split must be 'train', 'test' or 'all', not {split!r}")
    out = []
    for photo in EMBEDDED_PHOTOS:
        if split != "all" and photo.split != split:
            continue
        path = os.path.join(_package_dir(photo.package), photo.filename)
        out.append((photo.name, path))
    return out
