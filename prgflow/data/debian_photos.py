"""Real photographs that Debian packages install: a larger training corpus, fixed split, nothing shipped.

``debian_photos.json`` (next to this file) lists each photograph: the Debian
package that installs it, its installed path, SHA-256 and byte size (the
package version it was taken from), its licence and copyright line as the
package's ``/usr/share/doc/PACKAGE/copyright`` states them, and its split.
The split is fixed once by :func:`split_of`: a hash of the photograph's
*group* (all resolutions and crops of one wallpaper share a group, and the
manifest keeps a single file of each), about one in five to ``val``.

A source of a split (``debian-photos:train``, ``:val``, ``:all``; see
``prgflow.data.sources``) reads the files below an install root (``/`` by
default; or a folder holding packages unpacked with ``dpkg-deb -x``), skips
with one warning those missing or changed (another package version), and
decodes the rest once, downscaled to a short side of ``short_side`` px (the
paper trained on MS-COCO, about 640 x 480), into an in-process cache:
training then never decodes a multi-megapixel JPEG again.  When none of a
split is installed, the :class:`~prgflow.errors.DataError` names the
``apt-get install`` command that installs it.

Debian's ``opencv-doc`` images are never listed here: they are held out for
independent evaluation (docs/data.md, "The held-out rule").
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from dataclasses import dataclass, fields
from functools import lru_cache

import cv2
import numpy as np

from prgflow.data.image_size import ensure_min_side
from prgflow.errors import DataError

log = logging.getLogger(__name__)

MANIFEST_PATH = os.path.join(os.path.dirname(os.path.abspath(__file__)), "debian_photos.json")
SPLITS = ("train", "val", "all")
VAL_ONE_IN = 5  # about one group in five goes to validation
SHORT_SIDE = 480  # px after downscaling: MS-COCO's typical 640 x 480, room for the 300 px crop of the pair synthesis
HELD_OUT_PACKAGES = ("opencv-doc",)  # never train, tune or select on these (docs/data.md)


@dataclass(frozen=True)
class DebianPhoto:
    """One photograph of the manifest (``path`` is where its package installs it)."""

    name: str
    group: str  # one photograph: its resolutions and crops share a group, hence a split
    split: str  # "train" | "val"
    package: str
    version: str  # the package version whose file ``size`` and ``sha256`` describe
    path: str  # absolute, as the package installs it
    size: int
    sha256: str
    width: int
    height: int
    license: str  # SPDX id of the licence the package's copyright file gives this file
    copyright: str  # the copyright holder line of that file
    upstream: str = ""  # what the upstream metadata says, where it differs from the copyright file


def split_of(group: str) -> str:
    """The fixed split of a group: ``val`` when ``int(sha256(group), 16) % 5 == 0``, else ``train``."""
    return "val" if int(hashlib.sha256(group.encode("utf-8")).hexdigest(), 16) % VAL_ONE_IN == 0 else "train"


def read_manifest(path: str = MANIFEST_PATH) -> tuple[DebianPhoto, ...]:
    """The photographs of manifest ``path``; a :class:`DataError` of one line if it is not one."""
    try:
        with open(path, encoding="utf-8") as f:
            doc = json.load(f)
    except OSError as err:
        raise DataError(f"cannot read the photograph manifest {path} ({err.strerror or err}); reinstall prgflow") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise DataError(f"photograph manifest {path} is not valid JSON ({err})") from None
    rows = doc.get("photos") if isinstance(doc, dict) else None
    if not isinstance(rows, list):
        raise DataError(f"photograph manifest {path} has no list 'photos'")
    keys = {f.name for f in fields(DebianPhoto)}
    photos = []
    for i, row in enumerate(rows):
        try:
            photo = DebianPhoto(**{k: row[k] for k in keys if k in row})
        except (TypeError, KeyError) as err:
            raise DataError(f"photograph manifest {path}: entry {i} is malformed ({err})") from None
        if photo.split not in ("train", "val"):
            raise DataError(f"photograph manifest {path}: {photo.name} has split {photo.split!r}; use 'train' or 'val'")
        photos.append(photo)
    return tuple(photos)


def photos_of(split: str, manifest: str = MANIFEST_PATH) -> tuple[DebianPhoto, ...]:
    """The photographs of ``split`` ("train", "val" or "all")."""
    if split not in SPLITS:
        raise DataError(f"debian-photos split must be 'train', 'val' or 'all', not {split!r}")
    return tuple(p for p in read_manifest(manifest) if split == "all" or p.split == split)


def install_command(photos) -> str:
    """The one ``apt-get install`` command that installs every package of ``photos``."""
    return "apt-get install --no-install-recommends " + " ".join(sorted({p.package for p in photos}))


def installed_path(photo: DebianPhoto, root: str = "/") -> str:
    """Where ``photo`` lies below install root ``root`` (``/``, or a folder of unpacked packages)."""
    return os.path.join(root, photo.path.lstrip("/"))


def verified_bytes(photo: DebianPhoto, root: str = "/") -> tuple[bytes | None, str]:
    """``(the file's bytes, "")`` when installed as the manifest says; else ``(None, "missing" | "changed")``."""
    path = installed_path(photo, root)
    try:
        if os.path.getsize(path) != photo.size:
            return None, "changed"
        with open(path, "rb") as f:
            data = f.read()
    except OSError:
        return None, "missing"
    return (data, "") if hashlib.sha256(data).hexdigest() == photo.sha256 else (None, "changed")


def decode_downscaled(data: bytes, full_short_side: int, short_side: int = SHORT_SIDE) -> np.ndarray | None:
    """RGB uint8 image of encoded ``data`` downscaled to a short side of ``short_side`` (None if undecodable).

    ``full_short_side`` is the short side of the full image (the manifest's).  The
    JPEG decoder scales by 1/2, 1/4 or 1/8 while it decodes (far faster than a
    full decode), to the smallest size not below ``short_side``; area averaging
    then gives the exact size.  An image no larger than ``short_side`` is kept as it is.
    """
    factor = max(f for f in (1, 2, 4, 8) if f == 1 or full_short_side // f >= short_side)
    flag = {1: cv2.IMREAD_COLOR, 2: cv2.IMREAD_REDUCED_COLOR_2, 4: cv2.IMREAD_REDUCED_COLOR_4, 8: cv2.IMREAD_REDUCED_COLOR_8}
    img = cv2.imdecode(np.frombuffer(data, np.uint8), flag[factor])
    if img is None:
        return None
    h, w = img.shape[:2]
    if min(h, w) > short_side:
        f = short_side / min(h, w)
        img = cv2.resize(img, (max(short_side, round(w * f)), max(short_side, round(h * f))), interpolation=cv2.INTER_AREA)
    return np.ascontiguousarray(cv2.cvtColor(img, cv2.COLOR_BGR2RGB))


@dataclass(frozen=True)
class LoadedSplit:
    """The decoded photographs of one split below one root (shared by every source built from it)."""

    names: tuple[str, ...]
    files: tuple[str, ...]
    images: tuple[np.ndarray, ...]
    missing: int
    changed: int
    unreadable: int


@lru_cache(maxsize=8)
def load_split(split: str, root: str = "/", manifest: str = MANIFEST_PATH, short_side: int = SHORT_SIDE) -> LoadedSplit:
    """Verify and decode the photographs of ``split`` once per process; one warning for what was skipped."""
    spec = f"debian-photos:{split}"
    photos = photos_of(split, manifest)
    if not photos:
        raise DataError(f"{spec}: the photograph manifest {manifest} lists no photograph of this split")
    if not os.path.isdir(root):
        raise DataError(f"{spec}: install root {root} is not a folder; give / or a folder of unpacked packages")
    names, files, images = [], [], []
    counts = {"missing": 0, "changed": 0, "unreadable": 0}
    for photo in photos:
        data, why = verified_bytes(photo, root)
        img = decode_downscaled(data, min(photo.width, photo.height), short_side) if data is not None else None
        if img is None:
            counts[why or "unreadable"] += 1
            continue
        img.setflags(write=False)
        names.append(photo.name)
        files.append(installed_path(photo, root))
        images.append(img)
    where = "" if root == "/" else f" below {root}"
    unpack = "" if root == "/" else f" (or unpack their .deb files there with dpkg-deb -x)"
    if not images:
        raise DataError(
            f"{spec}: none of its {len(photos)} photographs is installed{where} as the manifest lists them "
            f"({counts['missing']} missing, {counts['changed']} another version); install them with: "
            f"{install_command(photos)}{unpack}  (embedded:train needs nothing installed)"
        )
    skipped = sum(counts.values())
    if skipped:
        log.warning(
            "%s: %d of %d photographs skipped (%d not installed%s, %d differ in size or sha256 from the manifest, "
            "%d undecodable); %s installs them",
            spec, skipped, len(photos), counts["missing"], where, counts["changed"], counts["unreadable"],
            install_command(photos),
        )
    return LoadedSplit(tuple(names), tuple(files), tuple(images), counts["missing"], counts["changed"], counts["unreadable"])


@dataclass
class DebianPhotoSource:
    """An image source over the decoded photographs of one split (``prgflow.data.sources.ImageSource``).

    ``skipped`` counts the manifest's photographs of the split that are not
    installed, changed or undecodable; ``names`` are the manifest's names (unique).
    """

    name: str
    names: tuple[str, ...]
    files: tuple[str, ...]
    images: tuple[np.ndarray, ...]
    skipped: int = 0
    min_side: int = 300

    def __len__(self) -> int:
        return len(self.images)

    def load(self, index: int) -> np.ndarray | None:
        img = self.images[index]
        return img.copy() if min(img.shape[:2]) >= self.min_side else ensure_min_side(img, self.min_side)


def debian_photos_source(
    split: str = "train", root: str = "/", manifest: str = MANIFEST_PATH, min_side: int = 300, short_side: int = SHORT_SIDE
) -> DebianPhotoSource:
    """The installed photographs of ``split`` below ``root`` (``~`` expanded), decoded once (``load_split``) and shared."""
    loaded = load_split(split, os.path.abspath(os.path.expanduser(root)), os.path.abspath(manifest), short_side)
    return DebianPhotoSource(
        name=f"debian-photos:{split}" if root == "/" else f"debian-photos:{split}:{root}",
        names=loaded.names,
        files=loaded.files,
        images=loaded.images,
        skipped=loaded.missing + loaded.changed + loaded.unreadable,
        min_side=min_side,
    )
