"""Pair synthesis, frozen sets, stream and image sources: known truth and bad input."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from prgflow.baselines import get_baseline
from prgflow.data import build_source, frozen_set, read_image_rgb, sample_pair, synthesize_pair
from prgflow.data.pairs import GAMMAS, PairConfig
from prgflow.data.procedural import procedural_image
from prgflow.data.sources import to_rgb_uint8
from prgflow.data.stream import PairStream, StreamConfig
from prgflow.errors import DataError, InputError
from prgflow.metrics import pair_errors

torch.set_num_threads(1)
OFF = (300 - 128) // 2


@pytest.fixture(scope="module")
def texture() -> np.ndarray:
    return procedural_image(11, 420)


@pytest.mark.parametrize("k", [3, 17, -25])
def test_pure_translation_pair_is_a_slice(texture: np.ndarray, k: int) -> None:
    # tx = k / 150 moves content right by exactly k px of the 300 px crop
    p1, p2 = synthesize_pair(texture, np.array([0.0, k / 150, 0.0]), (40, 50))
    crop = texture[50:350, 40:340]
    np.testing.assert_array_equal(p2, crop[OFF : OFF + 128, OFF - k : OFF - k + 128])
    np.testing.assert_array_equal(p1, crop[OFF : OFF + 128, OFF : OFF + 128])


@pytest.mark.parametrize("h", [[0.12, 0.08, -0.1], [-0.2, -0.15, 0.05], [0.05, 0.18, 0.17]])
def test_ecc_recovers_known_pair_below_a_tenth_of_a_pixel(texture: np.ndarray, h: list[float]) -> None:
    p1, p2 = synthesize_pair(texture, np.array(h), (20, 30))
    est = get_baseline("ecc").estimate(p1, p2)
    e_s, e_t = pair_errors(est[None], np.array([h]))
    assert e_s[0] < 0.1 and e_t[0] < 0.1, (est, h)


def test_sample_pair_labels_in_range_and_da_changes_only_photometry(texture: np.ndarray) -> None:
    from prgflow.data.augment import AugmentConfig

    clean = PairConfig(gamma=GAMMAS["gamma2"])
    da = PairConfig(gamma=GAMMAS["gamma2"], da=AugmentConfig())
    for i in range(20):
        p1, p2, h = sample_pair(texture, np.random.default_rng(i), clean)
        q1, q2, g = sample_pair(texture, np.random.default_rng(i), da, da_rng=np.random.default_rng(99))
        assert np.all(np.abs(h) <= GAMMAS["gamma2"])
        np.testing.assert_array_equal(h, g)
        assert p1.shape == p2.shape == (128, 128, 3) and p1.dtype == np.uint8
        assert not np.array_equal(p1, q1)


def test_frozen_sets_are_deterministic_and_share_labels() -> None:
    a = frozen_set("gamma1-clean", 12)
    frozen_set.cache_clear()
    c = frozen_set("gamma1-clean", 12)
    np.testing.assert_array_equal(a.p2, c.p2)
    d = frozen_set("gamma1-da", 12)
    np.testing.assert_array_equal(a.labels, d.labels)
    assert not np.array_equal(a.p1, d.p1)
    assert np.all(np.abs(a.labels) <= GAMMAS["gamma1"])
    g1, g2 = a.inputs(grey=True)
    assert g1.shape == (12, 128, 128, 1) and g1.dtype == np.uint8
    # Latin hypercube: one label per stratum of each parameter
    labels = frozen_set("gamma2-clean", 40).labels
    strata = np.floor((labels / np.array(GAMMAS["gamma2"]) + 1) / 2 * 40).astype(int)
    for j in range(3):
        assert sorted(strata[:, j]) == list(range(40))


def test_stream_batches() -> None:
    cfg = StreamConfig(source="embedded:train", batch_size=8, grey=True, gamma=GAMMAS["gamma1"])
    x, h = next(iter(PairStream(cfg)))
    assert x.shape == (8, 2, 128, 128) and x.dtype == torch.uint8
    assert h.shape == (8, 3) and torch.all(h.abs() <= torch.tensor(GAMMAS["gamma1"]))


# --- bad input ---------------------------------------------------------------


def test_missing_and_empty_folder(tmp_path) -> None:
    with pytest.raises(DataError, match="not found"):
        build_source(f"folder:{tmp_path / 'nope'}")
    (tmp_path / "notes.txt").write_text("no images here")
    with pytest.raises(DataError, match="no images"):
        build_source(f"folder:{tmp_path}")
    with pytest.raises(DataError, match="unknown image source"):
        build_source("flickr:cats")


def test_corrupt_and_tiny_images_are_skipped_and_counted(tmp_path) -> None:
    import cv2

    (tmp_path / "a_corrupt.jpg").write_bytes(b"\xff\xd8 this is not a jpeg")
    cv2.imwrite(str(tmp_path / "b_tiny.png"), np.zeros((10, 12, 3), np.uint8))
    cv2.imwrite(str(tmp_path / "c_small.png"), np.full((100, 150, 3), 128, np.uint8))
    with pytest.raises(DataError, match="corrupt"):
        read_image_rgb(str(tmp_path / "a_corrupt.jpg"))
    with pytest.raises(DataError, match="not found"):
        read_image_rgb(str(tmp_path / "missing.png"))
    src = build_source(f"folder:{tmp_path}")
    assert src.load(0) is None and src.load(1) is None
    assert src.skipped == 2
    img = src.load(2)  # small but readable: upscaled to a 300 px short side
    assert img.shape == (300, 450, 3)


def test_wrong_dtype_and_too_small_for_a_crop() -> None:
    with pytest.raises(DataError, match="dtype"):
        to_rgb_uint8(np.zeros((8, 8, 3), np.int32))
    with pytest.raises(InputError, match="smaller than the 300x300 crop"):
        sample_pair(np.zeros((200, 400, 3), np.uint8), np.random.default_rng(0))
    with pytest.raises(InputError, match="does not fit"):
        synthesize_pair(np.zeros((310, 310, 3), np.uint8), np.zeros(3), (20, 0))
    with pytest.raises(InputError, match="unknown frozen set"):
        frozen_set("gamma3-clean", 4)
    with pytest.raises(InputError, match="at least one pair"):
        frozen_set("gamma1-clean", 0)


def test_flight_sets_add_a_gamma_without_changing_the_papers_sets() -> None:
    # labels of the first pairs as drawn before the flight sets existed (seed 2020): every published number
    # was measured on these sets, so a new gamma must not shift their seed streams
    np.testing.assert_allclose(frozen_set("gamma1-clean", 3).labels[0], [-0.1642762948090989, -0.08244485114708106, -0.007095658503417934])
    np.testing.assert_allclose(frozen_set("gamma2-clean", 3).labels[2], [0.4191648436496235, -0.3134785982700678, 0.2965236376249773])
    f = frozen_set("flight-clean", 40)
    assert f.gamma == "flight" and not f.da
    assert np.all(np.abs(f.labels) <= GAMMAS["flight"])
    # flight-like: translations span gamma1's range, zoom stays within +-1 %
    assert np.abs(f.labels[:, 1:]).max() > 0.15 and np.abs(f.labels[:, 0]).max() <= 0.01
    np.testing.assert_array_equal(f.labels, frozen_set("flight-da", 40).labels)
