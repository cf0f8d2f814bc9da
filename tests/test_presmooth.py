"""Noise-adaptive pre-smoothing (prgflow.estimators.presmooth): the noise estimate, the ramp, the estimators."""

import numpy as np
import pytest

from prgflow.estimators.presmooth import DEFAULT_PRESMOOTHING, PreSmoothing, noise_sigma, pair_noise, presmooth_pair


def _noise_image(sigma: float, seed: int = 0, side: int = 128) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return 100.0 + sigma * rng.standard_normal((1, side, side))


@pytest.mark.parametrize("sigma", [2.0, 5.0, 13.0, 20.0])
def test_noise_sigma_reads_white_noise(sigma):
    # Immerkaer's estimator is unbiased for white Gaussian noise on a flat image
    assert noise_sigma(_noise_image(sigma)) == pytest.approx([sigma], rel=0.04)


def test_noise_sigma_ignores_planes_and_scales_with_the_image():
    y, x = np.mgrid[0:64, 0:64].astype(np.float64)
    plane = (3.0 * x - 2.0 * y + 7.0)[None]
    assert noise_sigma(plane)[0] == pytest.approx(0.0, abs=1e-4)
    noisy = _noise_image(4.0, seed=3, side=64)
    assert noise_sigma(noisy + plane)[0] == pytest.approx(noise_sigma(noisy)[0], rel=1e-4)
    assert noise_sigma(2.0 * noisy)[0] == pytest.approx(2.0 * noise_sigma(noisy)[0], rel=1e-5)


def test_noise_sigma_refuses_a_wrong_shape():
    with pytest.raises(ValueError, match=r"\[N, H, W\]"):
        noise_sigma(np.zeros((2, 2)))


def test_the_ramp():
    cfg = PreSmoothing(start=5.0, full=10.0, max_sigma=1.0)
    got = cfg.sigma(np.array([0.0, 5.0, 7.5, 10.0, 40.0, np.nan]))
    np.testing.assert_allclose(got, [0.0, 0.0, 0.5, 1.0, 1.0, 0.0])
    with pytest.raises(ValueError):
        PreSmoothing(start=10.0, full=5.0)


def test_clean_pairs_pass_bit_for_bit_and_noisy_ones_are_smoothed_alike():
    rng = np.random.default_rng(1)
    y, x = np.mgrid[0:128, 0:128] / 128.0
    smooth = (0.5 + 0.3 * np.sin(6 * x) * np.cos(5 * y)).astype(np.float32)[None, ..., None]
    a = np.repeat(smooth, 2, axis=0)
    b = a.copy()
    a[1] += rng.normal(0, 20 / 255, a[1].shape).astype(np.float32)  # pair 1: DA-like noise on one patch
    a2, b2 = presmooth_pair(a, b)
    assert np.array_equal(a2[0], a[0]) and np.array_equal(b2[0], b[0])  # pair 0 is clean
    assert pair_noise(a2[1:], a2[1:])[0] < 0.5 * pair_noise(a[1:], a[1:])[0]
    assert not np.array_equal(b2[1], b[1])  # the clean partner gets the same blur
    rgb = np.repeat(a, 3, axis=-1)
    r1, _ = presmooth_pair(rgb, np.repeat(b, 3, axis=-1))
    assert r1.shape == rgb.shape
    np.testing.assert_allclose(r1[..., 0], a2[..., 0], atol=1e-6)  # RGB of equal channels = grey
    assert DEFAULT_PRESMOOTHING.sigma(np.array([pair_noise(a[1:], b[1:])[0]]))[0] == pytest.approx(1.0)


def test_the_shipped_graph_under_da_noise_keeps_its_zoom():
    """On the paper's DA the shipped network's zoom collapses without it; with it the median comes back."""
    from prgflow.data import frozen_set
    from prgflow.estimators import create_estimator
    from prgflow.metrics import pair_errors

    fs = frozen_set("gamma1-da", n=48)
    raw = create_estimator("resnet4-t2s2-large@ort-fp32", presmooth=False)
    smooth = create_estimator("resnet4-t2s2-large@ort-fp32")
    assert smooth.card.presmooth and not raw.card.presmooth
    e_raw, _ = pair_errors(raw.estimate(fs.p1, fs.p2), fs.labels)
    e_smooth, _ = pair_errors(smooth.estimate(fs.p1, fs.p2), fs.labels)
    assert np.median(e_smooth) < 0.5 * np.median(e_raw)
    assert np.median(e_smooth) < 3.0


def test_clean_frozen_pairs_get_the_same_answer():
    from prgflow.data import frozen_set
    from prgflow.estimators import create_estimator

    fs = frozen_set("gamma1-clean", n=24)
    a, b = fs.p1.astype(np.float32) / 255, fs.p2.astype(np.float32) / 255
    quiet = DEFAULT_PRESMOOTHING.sigma(pair_noise(a, b)) == 0
    assert quiet.sum() >= 18
    raw = create_estimator("resnet4-t2s2-large@ort-fp32", presmooth=False).estimate(fs.p1[quiet], fs.p2[quiet])
    smooth = create_estimator("resnet4-t2s2-large@ort-fp32").estimate(fs.p1[quiet], fs.p2[quiet])
    np.testing.assert_array_equal(raw, smooth)


def test_the_refined_default_refines_the_smoothed_start():
    from prgflow.errors import RegistryError
    from prgflow.estimators import create_estimator
    from prgflow.estimators.registry import DEFAULT_ESTIMATOR

    est = create_estimator(DEFAULT_ESTIMATOR)
    assert est.base.card.presmooth and est.inner.inner is est.base
    assert not create_estimator(DEFAULT_ESTIMATOR, presmooth=False).base.card.presmooth
    assert not create_estimator("orb", presmooth=True).card.presmooth  # classical: nothing to smooth
    with pytest.raises(RegistryError, match="presmooth"):
        create_estimator("orb", presmooth="yes")


def test_estimate_images_says_whether_it_presmoothed(tmp_path):
    import cv2

    from prgflow.estimation_images import estimate_images

    rng = np.random.default_rng(5)
    base = cv2.GaussianBlur(rng.uniform(0, 255, (340, 340)).astype(np.float32), (0, 0), 3.0)
    base = 255 * (base - base.min()) / (base.max() - base.min())
    for name, img in (("a.png", base[10:310, 10:310]), ("b.png", base[14:314, 10:310])):
        cv2.imwrite(str(tmp_path / name), np.clip(img + rng.normal(0, 15, img.shape), 0, 255).astype(np.uint8))
    a, b = str(tmp_path / "a.png"), str(tmp_path / "b.png")
    on = estimate_images(a, b, refine=False)
    off = estimate_images(a, b, refine=False, presmooth=False)
    assert on["presmooth"] is True and off["presmooth"] is False
    assert estimate_images(a, b)["presmooth"] is True  # the refined default: its start is presmoothed
    assert abs(on["ty_px"] + 4.0) < 2.0  # content moved up by 4 px in image 2 (b is cut 4 px lower)
