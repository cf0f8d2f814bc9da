"""Noise-adaptive denoising of the refinement's patches (prgflow.refinement.denoise) and how the refinement uses it."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from prgflow.data.pairs import synthesize_pair
from prgflow.refinement import HybridConfig, RefinedEstimator, alignment_score
from prgflow.refinement.denoise import Denoising, denoise_pairs, pair_noise_levels


def _texture(seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    img = cv2.GaussianBlur(rng.uniform(0, 255, (420, 420)).astype(np.float32), (0, 0), 2.5)
    img = 40 + 170 * (img - img.min()) / (img.max() - img.min())
    return np.repeat(img.astype(np.uint8)[..., None], 3, axis=2)


def _pairs(h: np.ndarray, noise: float, n: int = 2) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(clean1, clean2, noisy1, noisy2)`` grey uint8 ``[n, 128, 128]`` pairs of known label ``h``."""
    rng = np.random.default_rng(7)
    cut = [synthesize_pair(_texture(i), np.asarray(h, float), (50, 60)) for i in range(n)]
    c1 = np.stack([cv2.cvtColor(a, cv2.COLOR_RGB2GRAY) for a, _ in cut])
    c2 = np.stack([cv2.cvtColor(b, cv2.COLOR_RGB2GRAY) for _, b in cut])
    noisy = [np.clip(np.round(c + rng.normal(0, noise, c.shape)), 0, 255).astype(np.uint8) for c in (c1, c2)]
    return c1, c2, noisy[0], noisy[1]


def test_a_clean_pair_is_left_exactly_as_it_is():
    c1, c2, _, _ = _pairs([0.05, 0.02, -0.03], 0.0)
    assert (pair_noise_levels(c1, c2) <= Denoising().start).all()
    w1, w2, denoised = denoise_pairs(c1, c2, Denoising())
    assert not denoised.any() and np.array_equal(w1, c1) and np.array_equal(w2, c2)


def test_a_noisy_pair_loses_its_noise_and_keeps_its_texture():
    c1, c2, n1, n2 = _pairs([0.05, 0.02, -0.03], 20.0)
    noise = pair_noise_levels(n1, n2)
    assert (noise > 15).all()  # the paper's DA noise reads 14-19 grey levels
    w1, w2, denoised = denoise_pairs(n1, n2, Denoising())
    assert denoised.all()
    assert (pair_noise_levels(w1, w2) < 0.85 * noise).all()  # a mild filter (h = 0.6 x noise): 20 -> 15-16
    for clean, noisy, den in ((c1, n1, w1), (c2, n2, w2)):
        err_noisy = np.abs(noisy.astype(float) - clean).mean()
        err_den = np.abs(den.astype(float) - clean).mean()
        assert err_den < 0.85 * err_noisy  # closer to the clean texture than the noisy patch was (16 -> 12.4)


@pytest.mark.parametrize("kwargs", [dict(start=-1.0), dict(strength=0.0), dict(template_px=6), dict(search_px=5)])
def test_bad_settings_are_refused(kwargs):
    with pytest.raises(ValueError):
        Denoising(**kwargs)


class _Start:
    """A start a few px off the truth, as a network would give."""

    def __init__(self, h) -> None:
        self.h = np.asarray(h, float)

    def estimate(self, p1, p2):
        return np.tile(self.h, (len(p1), 1))


def test_the_refinement_reports_the_zncc_of_the_patches_as_given():
    truth = np.array([0.08, 0.05, -0.04])
    _, _, n1, n2 = _pairs(truth, 20.0)
    start = _Start(truth + (0.02, -0.01, 0.01))
    res = RefinedEstimator(start, "start+lk", batched=True).estimate_with_score(n1, n2)
    for k in range(len(n1)):
        assert res.zncc[k] == pytest.approx(alignment_score(n1[k], n2[k], res.h[k], 1.0)[0], abs=1e-9)
        assert np.abs(res.h[k] - truth).max() < 0.01  # and it found the motion


def test_clean_pairs_refine_bit_for_bit_as_without_denoising():
    truth = np.array([-0.06, 0.03, 0.05])
    c1, c2, _, _ = _pairs(truth, 0.0)
    start = _Start(truth + (0.03, 0.01, -0.01))
    with_dn = RefinedEstimator(start, "s+lk", batched=True).estimate_with_score(c1, c2)
    without = RefinedEstimator(start, "s+lk", batched=True, config=HybridConfig(denoise=None)).estimate_with_score(c1, c2)
    assert np.array_equal(with_dn.h, without.h) and np.array_equal(with_dn.zncc, without.zncc)


@pytest.mark.parametrize("name", ["gamma1-clean", "gamma2-clean", "flight-clean"])
def test_no_pair_of_the_clean_test_sets_is_denoised(name):
    from prgflow.data.frozen import frozen_set
    from prgflow.refinement.hybrid import alignment_patches

    fs = frozen_set(name, 1000)
    v1, v2 = alignment_patches(fs.p1, fs.p2, "value")
    assert pair_noise_levels(v1, v2).max() <= Denoising().start


def test_no_frame_pair_of_a_noisy_simulated_flight_is_denoised(monkeypatch, tmp_path):
    import prgflow.refinement.hybrid as hybrid
    from prgflow.cli.main import main

    seen = []
    real = hybrid.denoise_pairs

    def spy(v1, v2, config):
        w1, w2, denoised = real(v1, v2, config)
        seen.append((len(v1), int(denoised.sum()), float(pair_noise_levels(v1, v2).max())))
        return w1, w2, denoised

    monkeypatch.setattr(hybrid, "denoise_pairs", spy)
    assert main(["fly", "--trajectory", "moon", "--duration", "3", "--camera-noise", "--no-plot",
                 "--out", str(tmp_path / "fly")]) == 0
    assert sum(n for n, _, _ in seen) > 20  # the default estimator refined the flight's pairs
    assert sum(d for _, d, _ in seen) == 0 and max(m for _, _, m in seen) < 2.0


@pytest.mark.parametrize("name", ["gamma1-da", "flight-da"])
def test_every_pair_of_the_da_test_sets_is_denoised(name):
    from prgflow.data.frozen import frozen_set
    from prgflow.refinement.hybrid import alignment_patches

    fs = frozen_set(name, 1000)
    v1, v2 = alignment_patches(fs.p1, fs.p2, "value")
    assert pair_noise_levels(v1, v2).min() > Denoising().start
