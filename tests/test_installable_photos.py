"""Photographs from Debian packages (prgflow.data.debian_photos): the manifest, the fixed split, the source.

Nothing here needs the packages installed: a fake install root (a tmp folder
holding a few generated JPEGs at the paths of a test manifest) stands in for
``/``.  The last tests check the real installed photographs and are skipped
where the packages are not installed.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import re

import cv2
import numpy as np
import pytest

from prgflow.data import build_source, frozen_set
from prgflow.data.debian_photos import (
    HELD_OUT_PACKAGES,
    MANIFEST_PATH,
    SHORT_SIDE,
    debian_photos_source,
    decode_downscaled,
    install_command,
    photos_of,
    read_manifest,
    split_of,
    verified_bytes,
)
from prgflow.errors import DataError
from prgflow.training.recipe import load_recipe

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXAMPLE_CONFIG = os.path.join(ROOT, "configs", "examples", "resnet4-t2s2-small-debian-photos.yaml")
PHOTOS = read_manifest()
# the packages whose copyright files were read, and the licences they give the listed files
REVIEWED_PACKAGES = {"lomiri-wallpapers-16.04", "lomiri-wallpapers-20.04", "mate-backgrounds", "plasma-workspace-wallpapers"}
FREE_LICENSES = {"CC0-1.0", "CC-BY-4.0", "CC-BY-SA-3.0", "CC-BY-SA-4.0", "GPL-2.0-or-later"}


# --- the shipped manifest ----------------------------------------------------------


def test_manifest_lists_unique_files_with_their_hash_size_and_licence() -> None:
    assert len(PHOTOS) >= 30
    for key in ("name", "path", "sha256", "group"):
        values = [getattr(p, key) for p in PHOTOS]
        assert len(set(values)) == len(values), f"duplicate {key}"
    for p in PHOTOS:
        assert p.package in REVIEWED_PACKAGES, p.name
        assert p.license in FREE_LICENSES, p.name
        assert p.copyright.strip() and p.version.strip(), p.name
        assert re.fullmatch(r"[0-9a-f]{64}", p.sha256), p.name
        assert p.size > 10_000 and min(p.width, p.height) >= SHORT_SIDE, p.name
        assert p.path.startswith("/usr/share/") and p.path.lower().endswith((".jpg", ".jpeg")), p.name


def test_nothing_comes_from_the_held_out_opencv_doc_images() -> None:
    assert HELD_OUT_PACKAGES == ("opencv-doc",)
    for p in PHOTOS:
        assert p.package not in HELD_OUT_PACKAGES and "opencv" not in p.path.lower() and "opencv" not in p.package


def test_split_is_the_fixed_hash_rule_and_keeps_each_photograph_in_one_split() -> None:
    for p in PHOTOS:
        assert p.split == split_of(p.group), p.name
    train, val = photos_of("train"), photos_of("val")
    assert len(train) + len(val) == len(photos_of("all")) == len(PHOTOS)
    assert {p.group for p in train}.isdisjoint({p.group for p in val})
    assert {p.path for p in train}.isdisjoint({p.path for p in val})
    assert 0.1 <= len(val) / len(PHOTOS) <= 0.3
    # one resolution of each photograph: no two files are sizes of one wallpaper (Name_3840x2160.jpg,
    # plasma's FOLDER/contents/images/WxH.jpg) and each group is a single file
    stems = [re.sub(r"[_-]?\d+x\d+$", "", os.path.splitext(p.path)[0]) for p in PHOTOS]
    assert len(set(stems)) == len(stems)
    plasma = [p.path.split("/contents/")[0] for p in PHOTOS if "/wallpapers/" in p.path]
    assert len(set(plasma)) == len(plasma)


def test_split_of_sends_about_one_group_in_five_to_val() -> None:
    assert split_of("mate/Wood") == "val" and split_of("plasma/Path") == "train"  # pinned: the split never moves
    n_val = sum(split_of(f"group-{i}") == "val" for i in range(5000))
    assert abs(n_val / 5000 - 0.2) < 0.02
    digest = int(hashlib.sha256(b"mate/Wood").hexdigest(), 16)
    assert digest % 5 == 0  # the rule as docs/data.md states it


def test_install_command_names_the_packages_of_each_split() -> None:
    cmd = install_command(photos_of("all"))
    assert cmd == "apt-get install --no-install-recommends " + " ".join(sorted(REVIEWED_PACKAGES))
    assert cmd in open(EXAMPLE_CONFIG, encoding="utf-8").read()
    assert cmd in open(os.path.join(ROOT, "docs", "data.md"), encoding="utf-8").read()


# --- a fake install root ------------------------------------------------------------


def _texture(h: int, w: int, seed: int) -> np.ndarray:
    """A smooth random colour texture (BGR uint8), JPEG-friendly."""
    rng = np.random.default_rng(seed)
    noise = rng.normal(size=(h // 8 + 1, w // 8 + 1, 3)).astype(np.float32)
    img = cv2.resize(noise, (w, h), interpolation=cv2.INTER_CUBIC)
    return np.clip(128 + 50 * img, 0, 255).astype(np.uint8)


def _fake_install(tmp_path, sizes: dict[str, tuple[int, int]], splits: dict[str, str] | None = None):
    """JPEGs at ``ROOT/usr/share/backgrounds/test/NAME.jpg`` and a manifest listing them: ``(root, manifest)``."""
    root = tmp_path / "root"
    folder = root / "usr" / "share" / "backgrounds" / "test"
    folder.mkdir(parents=True)
    rows = []
    for i, (name, (h, w)) in enumerate(sizes.items()):
        data = cv2.imencode(".jpg", _texture(h, w, i), [cv2.IMWRITE_JPEG_QUALITY, 95])[1].tobytes()
        (folder / f"{name}.jpg").write_bytes(data)
        rows.append({"name": f"test/{name}", "group": f"test/{name}", "split": (splits or {}).get(name, "train"),
                     "package": f"fake-{name}-wallpapers", "version": "1.0-1",
                     "path": f"/usr/share/backgrounds/test/{name}.jpg", "size": len(data),
                     "sha256": hashlib.sha256(data).hexdigest(), "width": w, "height": h,
                     "license": "CC0-1.0", "copyright": "2024, nobody"})
    manifest = tmp_path / "manifest.json"
    manifest.write_text(json.dumps({"photos": rows}), encoding="utf-8")
    return str(root), str(manifest)


def test_fake_install_is_found_downscaled_once_and_cached(tmp_path) -> None:
    root, manifest = _fake_install(tmp_path, {"big": (1000, 1500), "small": (400, 600), "tiny": (240, 320)})
    src = debian_photos_source("train", root=root, manifest=manifest)
    assert len(src) == 3 and src.skipped == 0
    assert src.names == ("test/big", "test/small", "test/tiny")
    assert src.name == f"debian-photos:train:{root}"
    big, small, tiny = (src.load(i) for i in range(3))
    assert big.shape == (SHORT_SIDE, 720, 3) and big.dtype == np.uint8
    # known truth: the reduced decode + area averaging is the full decode area-averaged, up to JPEG rounding
    full = cv2.cvtColor(cv2.imread(src.files[0], cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
    ref = cv2.resize(full, (720, SHORT_SIDE), interpolation=cv2.INTER_AREA)
    assert np.abs(big.astype(int) - ref.astype(int)).mean() < 2.0
    # below SHORT_SIDE: decoded at full size, pixel for pixel what the folder source reads
    assert np.array_equal(small, build_source(f"folder:{os.path.dirname(src.files[1])}").load(1))
    assert tiny.shape == (300, 400, 3)  # upscaled to the pair synthesis's 300 px crop, as every source does
    # decoded once per process: a second source shares the images; load hands out copies
    again = debian_photos_source("train", root=root, manifest=manifest)
    assert again.images is src.images
    assert src.load(0) is not src.images[0] and src.load(0).flags.writeable


def test_split_selection_and_mixture(tmp_path) -> None:
    root, manifest = _fake_install(tmp_path, {"a": (500, 700), "b": (500, 700), "c": (500, 700)}, {"b": "val"})
    assert debian_photos_source("train", root, manifest).names == ("test/a", "test/c")
    assert debian_photos_source("val", root, manifest).names == ("test/b",)
    assert len(debian_photos_source("all", root, manifest)) == 3
    with pytest.raises(DataError, match="'train', 'val' or 'all'"):
        debian_photos_source("test", root, manifest)


def test_missing_install_is_one_line_naming_the_apt_command(tmp_path) -> None:
    root, manifest = _fake_install(tmp_path, {"a": (500, 700), "b": (500, 700)})
    for f in os.listdir(os.path.join(root, "usr/share/backgrounds/test")):
        os.remove(os.path.join(root, "usr/share/backgrounds/test", f))
    with pytest.raises(DataError) as err:
        debian_photos_source("train", root, manifest)
    msg = str(err.value)
    assert "\n" not in msg and "none of its 2 photographs is installed" in msg
    assert "apt-get install --no-install-recommends fake-a-wallpapers fake-b-wallpapers" in msg
    # the spec form, with the shipped manifest, below an empty root: the packages of that split only
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(DataError) as err:
        build_source(f"debian-photos:val:{empty}")
    assert install_command(photos_of("val")) in str(err.value) and "\n" not in str(err.value)
    with pytest.raises(DataError, match="not a folder"):
        build_source(f"debian-photos:train:{tmp_path / 'nope'}")


def test_changed_and_missing_files_are_skipped_with_one_warning(tmp_path, caplog) -> None:
    root, manifest = _fake_install(tmp_path, {"a": (500, 700), "b": (500, 700), "c": (500, 700), "d": (500, 700)})
    folder = os.path.join(root, "usr/share/backgrounds/test")
    with open(os.path.join(folder, "b.jpg"), "r+b") as f:  # same size, other bytes: another package version
        f.seek(1000)
        f.write(b"\x00\x01\x02\x03")
    with open(os.path.join(folder, "c.jpg"), "ab") as f:  # another size
        f.write(b"\x00")
    os.remove(os.path.join(folder, "d.jpg"))
    photos = {p.name: p for p in read_manifest(manifest)}
    assert verified_bytes(photos["test/a"], root)[1] == ""
    assert [verified_bytes(photos[n], root) for n in ("test/b", "test/c", "test/d")] == [
        (None, "changed"), (None, "changed"), (None, "missing")]
    with caplog.at_level(logging.WARNING, logger="prgflow.data.debian_photos"):
        src = debian_photos_source("train", root, manifest)
        debian_photos_source("train", root, manifest)  # cached: no second warning
    assert src.names == ("test/a",) and src.skipped == 3
    warnings = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert len(warnings) == 1
    assert "3 of 4 photographs skipped (1 not installed" in warnings[0] and "2 differ in size or sha256" in warnings[0]
    assert "apt-get install --no-install-recommends" in warnings[0]


def test_bad_manifest_is_one_line(tmp_path) -> None:
    bad = tmp_path / "bad.json"
    for text, what in (("{not json", "not valid JSON"), ('{"photos": 3}', "no list"),
                       ('{"photos": [{"name": "x"}]}', "malformed")):
        bad.write_text(text, encoding="utf-8")
        with pytest.raises(DataError, match=what) as err:
            read_manifest(str(bad))
        assert "\n" not in str(err.value)
    with pytest.raises(DataError, match="cannot read"):
        read_manifest(str(tmp_path / "missing.json"))


def test_decode_downscaled_refuses_garbage() -> None:
    assert decode_downscaled(b"\xff\xd8 not a jpeg", 1000) is None


def test_example_config_validates_and_uses_the_split() -> None:
    (cfg,) = load_recipe(EXAMPLE_CONFIG)
    assert cfg.source == "debian-photos:train+procedural" and cfg.val_source == "debian-photos:val"


# --- the real installed photographs (skipped where the packages are not installed) ---------


def _installed() -> bool:
    return all(os.path.isfile(p.path) for p in PHOTOS)


needs_packages = pytest.mark.skipif(not _installed(), reason=f"needs: {install_command(PHOTOS)}")


@needs_packages
def test_installed_photographs_are_the_manifest_files() -> None:
    for p in PHOTOS:
        data, why = verified_bytes(p)
        assert why == "", f"{p.path}: {why} (package version {p.version} expected)"
        full = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
        assert full.shape[:2] == (p.height, p.width), p.name


@needs_packages
def test_installed_photographs_load_as_sources() -> None:
    train, val = build_source("debian-photos:train"), build_source("debian-photos:val")
    assert (len(train), len(val)) == (len(photos_of("train")), len(photos_of("val")))
    assert train.skipped == val.skipped == 0
    for src in (train, val):
        for i in range(len(src)):
            img = src.load(i)
            assert img.dtype == np.uint8 and img.ndim == 3 and min(img.shape[:2]) == SHORT_SIDE
    mix = build_source("debian-photos:train+procedural")
    assert mix.name == "debian-photos:train+procedural" and mix.load(0).shape[2] == 3
    fs = frozen_set("gamma1-clean", 8, source="debian-photos:val")
    assert fs.p1.shape == (8, 128, 128, 3)
