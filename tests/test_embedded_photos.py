"""The embedded photographs ship inside the package, byte for byte the files their origin packages ship.

The SHA-256 of each file below equals the one scikit-image's own data registry
(``skimage/data/_registry.py``) records for it; the scikit-learn and matplotlib
files were hashed from the installed packages when they were copied.  Same bytes,
same decoder: the frozen sets and the simulator's ground texture are unchanged.
"""

from __future__ import annotations

import hashlib
import os
import tomllib

import numpy as np
import pytest

from prgflow.data.embedded import EMBEDDED_PHOTOS, PHOTO_DIR, embedded_photo_paths
from prgflow.data.sources import read_image_rgb
from prgflow.errors import DataError

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

SHA256 = {
    "astronaut.png": "88431cd9653ccd539741b555fb0a46b61558b301d4110412b5bc28b5e3ea6cb5",
    "brick.png": "7966caf324f6ba843118d98f7a07746d22f6a343430add0233eca5f6eaaa8fcf",
    "camera.png": "b0793d2adda0fa6ae899c03989482bff9a42d3d5690fc7e3648f2795d730c23a",
    "chelsea.png": "596aa1e7cb875eb79f437e310381d26b338a81c2da23439704a73c4651e8c4bb",
    "china.jpg": "8378025ad2519d649d02e32bd98990db4ab572357d9f09841c2fbfbb4fefad29",
    "clock_motion.png": "f029226b28b642e80113d86622e9b215ee067a0966feaf5e60604a1e05733955",
    "coffee.png": "cc02f8ca188b167c775a7101b5d767d1e71792cf762c33d6fa15a4599b5a8de7",
    "coins.png": "f8d773fc9cfa6f4d8e5942dc34d0a0788fcaed2a4fefbbed0aef5398d7ef4cba",
    "color.png": "7d2df993de2b4fa2a78e04e5df8050f49a9c511aa75e59ab3bd56ac9c98aef7e",
    "flower.jpg": "a77f6ec41e353afdf8bdff2ea981b2955535d8d83294f8cfa49cf4e423dd5638",
    "grace_hopper.jpg": "a8ca6d734765703b09728ab47fe59f473d93ae3967fc24c7c0288c3c7adb7130",
    "grass.png": "b6b6022426b38936c43a4ac09635cd78af074e90f42ffa8227ac8b7452d39f89",
    "gravel.png": "c48615b451bf1e606fbd72c0aa9f8cc0f068ab7111ef7d93bb9b0f2586440c12",
    "hubble_deep_field.jpg": "3a19c5dd8a927a9334bb1229a6d63711b1c0c767fb27e2286e7c84a3e2c2f5f4",
    "ihc.png": "f8dd1aa387ddd1f49d8ad13b50921b237df8e9b262606d258770687b0ef93cef",
    "moon.png": "78739619d11f7eb9c165bb5d2efd4772cee557812ec847532dbb1d92ef71f577",
    "motorcycle_left.png": "db18e9c4157617403c3537a6ba355dfeafe9a7eabb6b9b94cb33f6525dd49179",
    "motorcycle_right.png": "5fc913ae870e42a4b662314bc904d1786bcad8e2f0b9b67dba5a229406357797",
    "page.png": "341a6f0a61557662b02734a9b6e56ec33a915b2c41886b97509dedf2a43b47a3",
    "rocket.jpg": "c2dd0de7c538df8d111e479619b129464d0269d0ae5fd18ca91d33a7fdfea95c",
    "text.png": "bd84aa3a6e3c9887850d45d606c96b2e59433fbef50338570b63c319e668e6d1",
}


def _sha256(path: str) -> str:
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def test_every_photograph_is_shipped_unmodified():
    assert sorted(p.filename for p in EMBEDDED_PHOTOS) == sorted(SHA256)
    for p in EMBEDDED_PHOTOS:
        assert os.path.dirname(p.path) == PHOTO_DIR
        assert _sha256(p.path) == SHA256[p.filename], p.filename


def test_the_split_is_fixed_and_disjoint():
    train, test = embedded_photo_paths("train"), embedded_photo_paths("test")
    assert len(train) == 15 and len(test) == 6 and len(embedded_photo_paths("all")) == 21
    assert not {n for n, _ in train} & {n for n, _ in test}
    assert [n for n, _ in test] == ["chelsea", "coffee", "rocket", "gravel", "text", "grace_hopper"]
    with pytest.raises(DataError, match="'train', 'test' or 'all'"):
        embedded_photo_paths("val")


def test_each_photograph_has_a_licence_note_and_is_package_data():
    with open(os.path.join(PHOTO_DIR, "LICENSES.md"), encoding="utf-8") as f:
        note = f.read()
    for p in EMBEDDED_PHOTOS:
        assert f"| {p.filename}" in note or f", {p.filename} |" in note, p.filename
    with open(os.path.join(ROOT, "pyproject.toml"), "rb") as f:
        package_data = tomllib.load(f)["tool"]["setuptools"]["package-data"]["prgflow"]
    assert "data/photos/*" in package_data


def _origin_dir(origin: str) -> str:
    if origin == "skimage":
        return os.path.join(os.path.dirname(pytest.importorskip("skimage").__file__), "data")
    if origin == "sklearn":
        return os.path.join(os.path.dirname(pytest.importorskip("sklearn").__file__), "datasets", "images")
    return os.path.join(pytest.importorskip("matplotlib").get_data_path(), "sample_data")


@pytest.mark.parametrize("origin", ["skimage", "sklearn", "matplotlib"])
def test_pixels_equal_those_read_from_the_origin_package(origin):
    """Where the package the photographs came from is installed, both copies decode to the same array."""
    base = _origin_dir(origin)
    photos = [p for p in EMBEDDED_PHOTOS if p.origin == origin]
    assert photos
    for p in photos:
        ours, theirs = read_image_rgb(p.path), read_image_rgb(os.path.join(base, p.filename))
        assert ours.dtype == theirs.dtype == np.uint8 and np.array_equal(ours, theirs), p.filename
