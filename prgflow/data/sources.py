"""Image sources: a folder (COCO layout recognised), the embedded photographs,
the procedural generator, and mixtures of them.

Every source yields ``H x W x 3`` uint8 RGB images whose short side is at least
``min_side`` (smaller ones are upscaled, as the protocol says).  An unreadable
image is skipped with a warning and counted in ``source.skipped``; an empty or
missing folder is a :class:`~prgflow.errors.DataError`.

Spec strings (``build_source``)::

    embedded:train | embedded:test | embedded:all
    debian-photos:train|val|all[:ROOT]  photographs Debian packages install (prgflow.data.debian_photos)
    procedural[:N]                      N virtual images (default 100000)
    procedural-val[:N]                  a disjoint seed range, for validation
    folder:PATH                         every image below PATH, recursively
    coco:PATH[:SPLIT]                   PATH holds train2014/ val2014/ test2014/
    A+B                                 mixture, images drawn from A and B alike
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass, field
from typing import Protocol

import cv2
import numpy as np

from prgflow.data.debian_photos import debian_photos_source
from prgflow.data.image_size import ensure_min_side
from prgflow.data.embedded import embedded_photo_paths
from prgflow.data.procedural import procedural_image
from prgflow.errors import DataError

log = logging.getLogger(__name__)

IMAGE_EXTENSIONS = (".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".webp", ".pgm", ".ppm")
COCO_SPLITS = ("train2014", "val2014", "test2014")


class ImageSource(Protocol):
    name: str

    def __len__(self) -> int: ...

    def load(self, index: int) -> np.ndarray | None:
        """RGB uint8 image ``index`` (or ``None`` when unreadable: skipped, counted)."""


def to_rgb_uint8(img: np.ndarray) -> np.ndarray:
    """Grey/RGB/RGBA, uint8/uint16/float in [0,1] -> ``H x W x 3`` uint8 RGB."""
    if img.dtype == np.uint16:
        img = (img / 257.0).round().astype(np.uint8)
    elif img.dtype in (np.float32, np.float64):
        scale = 255.0 if img.max() <= 1.0 else 1.0
        img = np.clip(img * scale, 0, 255).round().astype(np.uint8)
    elif img.dtype == np.bool_:
        img = img.astype(np.uint8) * 255
    elif img.dtype != np.uint8:
        raise DataError(f"unsupported image dtype {img.dtype}; give uint8, uint16 or float images")
    if img.ndim == 2:
        img = np.repeat(img[..., None], 3, axis=-1)
    elif img.ndim == 3 and img.shape[-1] == 4:
        img = img[..., :3]
    elif img.ndim == 3 and img.shape[-1] == 1:
        img = np.repeat(img, 3, axis=-1)
    if img.ndim != 3 or img.shape[-1] != 3:
        raise DataError(f"cannot interpret an image of shape {img.shape}")
    return np.ascontiguousarray(img)


def read_image_rgb(path: str) -> np.ndarray:
    """Read an image file as RGB uint8 (16-bit and grey handled); DataError if unreadable."""
    if not os.path.isfile(path):
        raise DataError(f"image file not found: {path}")
    data = np.fromfile(path, dtype=np.uint8)
    img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if img is None:
        raise DataError(f"cannot decode image {path}: the file is corrupt or not an image")
    if img.ndim == 3 and img.shape[-1] == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    elif img.ndim == 3 and img.shape[-1] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2RGB)
    return to_rgb_uint8(img)


@dataclass
class FileListSource:
    """Images from a list of files; unreadable files are skipped and counted."""

    name: str
    paths: list[str]
    min_side: int = 300
    min_readable_side: int = 32
    skipped: int = 0
    _bad: set[int] = field(default_factory=set)

    def __len__(self) -> int:
        return len(self.paths)

    def load(self, index: int) -> np.ndarray | None:
        if index in self._bad:
            return None
        path = self.paths[index]
        try:
            img = read_image_rgb(path)
        except DataError as err:
            self._skip(index, str(err))
            return None
        if min(img.shape[:2]) < self.min_readable_side:
            self._skip(index, f"{path} is {img.shape[1]}x{img.shape[0]} px, too small to crop from")
            return None
        return ensure_min_side(img, self.min_side)

    def _skip(self, index: int, why: str) -> None:
        self._bad.add(index)
        self.skipped += 1
        log.warning("skipping image (%d skipped so far): %s", self.skipped, why)


def folder_source(root: str, min_side: int = 300) -> FileListSource:
    """Every image below ``root``, recursively, sorted (deterministic order)."""
    if not os.path.isdir(root):
        raise DataError(f"image folder not found: {root} (give an existing folder of images)")
    paths = []
    for dirpath, _dirs, files in os.walk(root):
        for f in files:
            if f.lower().endswith(IMAGE_EXTENSIONS):
                paths.append(os.path.join(dirpath, f))
    if not paths:
        raise DataError(f"no images ({', '.join(IMAGE_EXTENSIONS)}) found below {root}")
    paths.sort()
    return FileListSource(name=f"folder:{root}", paths=paths, min_side=min_side)


def coco_source(root: str, split: str = "train2014", min_side: int = 300) -> FileListSource:
    """MS-COCO layout: ``root/train2014``, ``root/val2014``, ``root/test2014``."""
    if split not in COCO_SPLITS:
        raise DataError(f"COCO split must be one of {COCO_SPLITS}, not {split!r}")
    folder = os.path.join(root, split)
    if not os.path.isdir(folder):
        found = [s for s in COCO_SPLITS if os.path.isdir(os.path.join(root, s))]
        raise DataError(f"{folder} not found; {root} has COCO splits {found or 'none'}")
    src = folder_source(folder, min_side=min_side)
    src.name = f"coco:{root}:{split}"
    return src


def embedded_source(split: str = "train", min_side: int = 300) -> FileListSource:
    paths = [p for _n, p in embedded_photo_paths(split)]
    missing = [p for p in paths if not os.path.isfile(p)]
    if missing:
        raise DataError(f"embedded photographs missing from the installed package (prgflow/data/photos): {missing}; reinstall prgflow")
    return FileListSource(name=f"embedded:{split}", paths=paths, min_side=min_side)


VALIDATION_SEED = 900_000_001  # procedural validation images never overlap training seeds (1_000_003 + i)


@dataclass
class ProceduralSource:
    """``count`` virtual procedural images; image ``i`` is ``procedural_image(seed + i)``."""

    count: int = 100_000
    seed: int = 1_000_003
    size: int = 512
    name: str = "procedural"
    skipped: int = 0

    def __len__(self) -> int:
        return self.count

    def load(self, index: int) -> np.ndarray | None:
        return procedural_image(self.seed + index, self.size)


@dataclass
class MixtureSource:
    """Indices ``[0, n_parts * max_len)``; index ``i`` picks part ``i % n_parts``."""

    parts: list
    name: str = "mix"

    def __post_init__(self) -> None:
        self.name = "+".join(p.name for p in self.parts)

    @property
    def skipped(self) -> int:
        return sum(p.skipped for p in self.parts)

    def __len__(self) -> int:
        return len(self.parts) * max(len(p) for p in self.parts)

    def load(self, index: int) -> np.ndarray | None:
        part = self.parts[index % len(self.parts)]
        return part.load((index // len(self.parts)) % len(part))


def _count(spec: str, text: str, default: int) -> int:
    """The ``N`` of ``procedural:N``: a positive whole number (``default`` when left out)."""
    if not text:
        return default
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise DataError(f"image source {spec!r}: N must be a positive whole number of images, e.g. procedural:1000")
    return n


def build_source(spec: str, min_side: int = 300):
    """Build an image source from a spec string (see module docstring)."""
    if "+" in spec:
        return MixtureSource([build_source(s, min_side) for s in spec.split("+")])
    kind, _, rest = spec.partition(":")
    if kind == "embedded":
        return embedded_source(rest or "train", min_side)
    if kind == "debian-photos":
        split, _, root = rest.partition(":")
        return debian_photos_source(split or "train", root or "/", min_side=min_side)
    if kind == "procedural":
        return ProceduralSource(count=_count(spec, rest, 100_000))
    if kind == "procedural-val":
        return ProceduralSource(count=_count(spec, rest, 10_000), seed=VALIDATION_SEED, name="procedural-val")
    if kind == "folder":
        return folder_source(rest, min_side)
    if kind == "coco":
        root, _, split = rest.rpartition(":") if rest.endswith(COCO_SPLITS) else (rest, "", "train2014")
        return coco_source(root, split or "train2014", min_side)
    if os.path.isdir(spec):
        return folder_source(spec, min_side)
    raise DataError(
        f"unknown image source {spec!r}; use embedded:train|test, debian-photos:train|val, procedural[:N], folder:PATH, coco:PATH[:SPLIT], or A+B"
    )
