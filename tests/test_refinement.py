"""Deep-initialised refinement (IC Lucas-Kanade), its hybrid estimator and the confidence score."""

from __future__ import annotations

import numpy as np
import pytest

from prgflow.baselines import get_baseline
from prgflow.baselines.base import as_grey_patch
from prgflow.data import build_source, synthesize_pair
from prgflow.errors import CheckpointError, RegistryError
from prgflow.metrics import pair_errors
from prgflow.refinement.confidence import (
    Calibration,
    confidence_from_zncc,
    expected_calibration_error,
    fit_calibration,
    load_calibration,
    reliability,
)
from prgflow.refinement.hybrid import HybridConfig, RefinedEstimator
from prgflow.refinement.lucas_kanade import LKConfig, alignment_score, label_to_pixel, pixel_to_label, refine


@pytest.fixture(scope="module")
def image() -> np.ndarray:
    return build_source("embedded:test").load(0)


def _pair(image: np.ndarray, h: np.ndarray, xy=(40, 0)) -> tuple[np.ndarray, np.ndarray]:
    p1, p2 = synthesize_pair(image, np.asarray(h, float), xy)
    return as_grey_patch(p1), as_grey_patch(p2)


def _err(h: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    es, et = pair_errors(np.asarray(h, float)[None], np.asarray(truth, float)[None])
    return float(es[0]), float(et[0])


def test_label_pixel_round_trip() -> None:
    h = np.array([0.12, -0.05, 0.07])
    a, b = label_to_pixel(h)
    assert a == pytest.approx(1.12) and b == pytest.approx([-7.5, 10.5])
    assert pixel_to_label(a, b) == pytest.approx(h)


def test_refine_from_the_truth_stays_there(image: np.ndarray) -> None:
    truth = np.array([0.1, 0.08, -0.06])
    g1, g2 = _pair(image, truth)
    r = refine(g1, g2, truth)
    es, et = _err(r.h, truth)
    assert r.ok and es < 0.1 and et < 0.05
    assert r.zncc > 0.99


@pytest.mark.parametrize("truth,start", [
    ([0.1, 0.08, -0.06], [0.0, 0.0, 0.0]),  # 12 px of shift and a 10 % zoom from the identity
    ([-0.15, -0.1, 0.05], [-0.05, -0.03, 0.0]),  # a network-sized error (about 10 paper px)
])
def test_refine_converges_from_a_wrong_start(image: np.ndarray, truth, start) -> None:
    g1, g2 = _pair(image, truth)
    e0 = sum(_err(start, truth))
    r = refine(g1, g2, np.array(start, float), LKConfig(levels=4, iterations=(40, 30, 20, 10)))
    es, et = _err(r.h, truth)
    assert e0 > 8 and r.ok and r.converged
    assert es < 0.1 and et < 0.05


def test_refine_is_invariant_to_gain_and_bias(image: np.ndarray) -> None:
    truth = np.array([0.05, -0.04, 0.03])
    g1, g2 = _pair(image, truth)
    g2 = np.clip(0.6 * g2.astype(np.float32) + 60, 0, 255).astype(np.uint8)
    r = refine(g1, g2, np.zeros(3))
    es, et = _err(r.h, truth)
    assert r.ok and es < 0.2 and et < 0.1


def test_refine_reports_divergence_on_a_flat_patch() -> None:
    flat = np.full((128, 128), 90, np.uint8)
    r = refine(flat, flat, np.zeros(3))
    assert not r.ok and np.isnan(r.h).all()


def test_alignment_score_separates_right_from_wrong(image: np.ndarray) -> None:
    truth = np.array([0.1, 0.08, -0.06])
    g1, g2 = _pair(image, truth)
    right, overlap = alignment_score(g1, g2, truth)
    wrong, _ = alignment_score(g1, g2, truth + np.array([0.0, 0.05, 0.0]))  # 7.5 px off
    assert right > 0.98 and overlap > 0.5
    assert wrong < right - 0.1
    assert np.isnan(alignment_score(g1, g2, np.full(3, np.nan))[0])


class _Constant:
    """An 'inner estimator' that always says the same thing (batched like a network)."""

    def __init__(self, h) -> None:
        self.h = np.asarray(h, float)

    def estimate(self, p1, p2):
        return np.tile(self.h, (len(p1), 1))


def test_hybrid_refines_the_inner_estimate_and_restarts_when_it_is_far(image: np.ndarray) -> None:
    truths = np.array([[0.05, 0.03, -0.02], [0.2, -0.15, 0.15]])
    pairs = [_pair(image, t, xy) for t, xy in zip(truths, [(10, 0), (120, 0)])]
    g1 = np.stack([p[0] for p in pairs])
    g2 = np.stack([p[1] for p in pairs])
    est = RefinedEstimator(_Constant([0.0, 0.0, 0.0]), "const+lk", batched=True)
    res = est.estimate_with_score(g1, g2)
    es, et = pair_errors(res.h, truths)
    assert (es < 0.2).all() and (et < 0.1).all()
    assert (res.zncc > 0.95).all()
    assert res.source[0] == "inner"  # close enough: the inner start was refined
    assert est.estimate(g1[0], g2[0]).shape == (3,)


def test_hybrid_falls_back_to_the_inner_estimate_when_nothing_aligns() -> None:
    rng = np.random.default_rng(0)
    g1 = rng.integers(0, 255, (1, 128, 128), dtype=np.uint8)
    g2 = rng.integers(0, 255, (1, 128, 128), dtype=np.uint8)  # unrelated noise
    inner = np.array([0.01, 0.02, 0.03])
    est = RefinedEstimator(_Constant(inner), "const+lk", batched=True, config=HybridConfig(restarts=(), zoom_starts=()))
    res = est.estimate_with_score(g1, g2)
    assert np.isfinite(res.h).all()
    assert res.zncc[0] < 0.5  # and it says so
    if res.source[0] == "inner-unrefined":
        assert res.h[0] == pytest.approx(inner)


def test_hybrid_refines_a_close_start_on_the_fine_levels_only(image: np.ndarray, monkeypatch) -> None:
    import prgflow.refinement.hybrid as hybrid

    truth = np.array([0.06, 0.04, -0.03])
    g1, g2 = _pair(image, truth)
    close = truth + np.array([0.004, 0.003, -0.002])  # about half a paper px off: the start already aligns
    assert alignment_score(g1, g2, close)[0] >= HybridConfig().fine_start_zncc
    levels_run = []
    real = hybrid._refine_prepared

    def spy(pp, h0, cfg):
        levels_run.append(cfg.levels)
        return real(pp, h0, cfg)

    monkeypatch.setattr(hybrid, "_refine_prepared", spy)
    res = RefinedEstimator(_Constant(close), "const+lk", batched=True).estimate_with_score(g1[None], g2[None])
    assert levels_run == [2] and res.source[0] == "inner"
    es, et = _err(res.h[0], truth)
    assert es < 0.1 and et < 0.05
    full = RefinedEstimator(_Constant(close), "const+lk", batched=True, config=HybridConfig(fine_start_zncc=2.0))
    levels_run.clear()
    res_full = full.estimate_with_score(g1[None], g2[None])
    assert levels_run == [4]  # > 1: always the whole pyramid
    assert res.h[0] == pytest.approx(res_full.h[0], abs=2e-4)
    far = truth + np.array([0.0, 0.06, 0.0])  # 9 px off: the start's ZNCC is low, the whole pyramid runs
    assert alignment_score(g1, g2, far)[0] < HybridConfig().fine_start_zncc
    levels_run.clear()
    RefinedEstimator(_Constant(far), "const+lk", batched=True).estimate_with_score(g1[None], g2[None])
    assert levels_run[0] == 4


def test_hybrid_score_is_the_alignment_score_of_its_estimate(image: np.ndarray) -> None:
    # the odometry pipeline reuses this ZNCC for the confidence instead of scoring the pair again
    truths = np.array([[0.05, 0.03, -0.02], [-0.04, 0.0, 0.05]])
    pairs = [_pair(image, t, xy) for t, xy in zip(truths, [(10, 0), (60, 0)])]
    g1, g2 = np.stack([p[0] for p in pairs]), np.stack([p[1] for p in pairs])
    res = RefinedEstimator(_Constant([0.0, 0.0, 0.0]), "const+lk", batched=True).estimate_with_score(g1, g2)
    for k in range(2):
        assert res.zncc[k] == pytest.approx(alignment_score(g1[k], g2[k], res.h[k])[0], abs=1e-6)


def test_lk_small_solvers_match_numpy() -> None:
    from prgflow.refinement.lucas_kanade import _median, _solve3

    rng = np.random.default_rng(1)
    for n in (1, 2, 7, 16, 1001):
        v = rng.normal(size=n).astype(np.float32)
        assert _median(v) == pytest.approx(float(np.median(v)))
    m = rng.normal(size=(3, 50)).astype(np.float32)
    hess, grad = m @ m.T, rng.normal(size=3).astype(np.float32)
    assert _solve3(hess, grad) == pytest.approx(np.linalg.solve(hess.astype(np.float64), grad.astype(np.float64)), rel=1e-9)
    assert _solve3(np.zeros((3, 3)), grad) is None


def test_refined_names_resolve_in_the_registries() -> None:
    from prgflow.odometry.flow_estimators import build_flow_estimator

    from prgflow.estimators import one_pair_estimator

    assert one_pair_estimator("fft+lk").card.name == "fft+lk"
    assert build_flow_estimator("identity+lk").name == "identity+lk"
    with pytest.raises(RegistryError, match="cannot refine 'nonsense'"):
        one_pair_estimator("nonsense+lk")


def test_fit_calibration_recovers_a_known_logistic() -> None:
    rng = np.random.default_rng(1)
    zncc = 1 - 10 ** -rng.uniform(0, 4, 20000)  # feature x uniform on [0, 4]
    x = -np.log10(1 - zncc)
    p_true = 1 / (1 + np.exp(-(2.0 * x - 3.0)))
    good = rng.random(20000) < p_true
    error = np.where(good, 0.5, 20.0)
    cal = fit_calibration(zncc, error, good_px=2.0, fitted_on="synthetic")
    assert cal.weight == pytest.approx(2.0, rel=0.1) and cal.bias == pytest.approx(-3.0, rel=0.1)
    conf = confidence_from_zncc(zncc, cal)
    rows = reliability(conf, error, 2.0)
    assert sum(r["n"] for r in rows) == 20000
    assert expected_calibration_error(rows) < 0.03


def test_confidence_is_zero_without_an_estimate_and_monotone() -> None:
    cal = Calibration(weight=2.0, bias=-3.0, good_px=2.0, fitted_on="test")
    c = confidence_from_zncc(np.array([np.nan, 0.5, 0.99, 0.9999]), cal)
    assert c[0] == 0.0
    assert np.all(np.diff(c[1:]) > 0) and np.all((c >= 0) & (c <= 1))


def test_shipped_calibration_loads_and_a_corrupt_one_is_a_clear_error(tmp_path) -> None:
    cal = load_calibration()
    assert cal.weight > 0  # better alignment -> more confidence
    bad = tmp_path / "c.json"
    bad.write_text("{not json")
    with pytest.raises(CheckpointError, match="bench confidence"):
        load_calibration(str(bad))


def test_estimator_api_refines_and_reports_confidence(image: np.ndarray) -> None:
    from prgflow import Estimator

    truth = np.array([0.08, -0.05, 0.04])
    p1, p2 = synthesize_pair(image, truth, (100, 0))
    est = Estimator.from_pretrained("resnet4-t2s2-large")
    h, conf = est.estimate_with_confidence(p1, p2)  # one RGB pair -> [1, 3], [1]
    es, et = pair_errors(h, truth[None])
    assert h.shape == (1, 3) and conf.shape == (1,)
    assert es[0] < 0.2 and et[0] < 0.1 and conf[0] > 0.9
    h_net, conf_net = est.estimate_with_confidence(p1, p2, refine=False)
    assert conf_net[0] < conf[0]
    assert h_net[0] == pytest.approx(est.estimate(p1, p2), abs=1e-6)


# --- certifiability: a ZNCC cannot certify what the patches cannot show -------------------------------


def _texture(size: int = 128, sigma: float = 1.5, seed: int = 0) -> np.ndarray:
    import cv2

    noise = np.random.default_rng(seed).uniform(0, 255, (size + 64, size + 64)).astype(np.float32)
    img = cv2.GaussianBlur(noise, (0, 0), sigma)[32:-32, 32:-32]
    return np.round((img - img.min()) / (img.max() - img.min()) * 255).astype(np.uint8)


def test_weakest_structure_length_matches_known_patterns() -> None:
    from prgflow.refinement.confidence import weakest_structure_px

    ramp = np.tile(np.linspace(0, 255, 128), (128, 1))
    stripes = np.tile(127 + 100 * np.sin(np.arange(128) / 3.0), (128, 1))  # texture along x only
    assert weakest_structure_px(ramp) == np.inf  # zoom and shift only rescale a ramp: gain/bias projected out
    assert weakest_structure_px(np.full((128, 128), 9.0)) == np.inf
    assert weakest_structure_px(stripes) > 1e3  # nothing constrains ty
    fine, coarse = weakest_structure_px(_texture(sigma=1.5)), weakest_structure_px(_texture(sigma=6.0))
    assert fine < 8 < coarse < 37  # a blur lengthens the structure; both still certifiable
    # for Gaussian-correlated texture 1 - ZNCC(d) ~ d^2 / (2 L^2): check against a real shift of 1 px
    import cv2

    big = _texture(256, sigma=4.0)
    p1, p2 = big[64:192, 64:192], big[64:192, 65:193]
    z = float(np.corrcoef(cv2.GaussianBlur(p1.astype(float), (0, 0), 1).ravel(), cv2.GaussianBlur(p2.astype(float), (0, 0), 1).ravel())[0, 1])
    length = weakest_structure_px(p1)
    assert 1 - z > 0.5 / length**2  # the weakest direction is no stiffer than the x-shift


def test_certifiability_is_one_at_the_optimum_of_textured_pairs(image: np.ndarray) -> None:
    from prgflow.refinement.confidence import certifiability, optimum_distance

    cal = load_calibration()
    truth = np.array([0.1, 0.08, -0.06])
    g1, g2 = _pair(image, truth)
    assert optimum_distance(g1, g2, truth) < 0.2
    assert certifiability(g1, g2, truth, cal) == 1.0


def test_optimum_distance_measures_a_known_error_on_smooth_content() -> None:
    """On a blurred patch a 6 % zoom error keeps ZNCC ~0.99, but the score's optimum lies ~5.4 paper px away."""
    import cv2

    from prgflow.refinement.confidence import certifiability, optimum_distance

    blur = cv2.GaussianBlur(_texture(sigma=1.5), (0, 0), 8)
    wrong = np.array([0.06, 0.0, 0.0])
    z, _ = alignment_score(blur, blur, wrong)
    assert z > 0.97  # what fooled the ZNCC-only confidence
    assert optimum_distance(blur, blur, wrong) == pytest.approx(90.5 * 0.06, abs=1.0)
    assert certifiability(blur, blur, wrong, load_calibration()) == 0.0
    assert certifiability(blur, blur, np.zeros(3), load_calibration()) == 1.0  # the right answer stays certified


def test_certifiability_does_not_fire_on_the_frozen_textured_pairs() -> None:
    """The new term leaves the calibration alone where it was right: refined estimates of the frozen pairs."""
    from prgflow.data import frozen_set
    from prgflow.refinement.confidence import structure_term

    cal = load_calibration()
    fs = frozen_set("gamma1-clean", 60)
    g1, g2 = fs.inputs(True)
    terms = np.array([structure_term(a[..., 0], b[..., 0], cal) for a, b in zip(g1, g2)])
    assert np.mean(terms == 1.0) >= 0.95


@pytest.fixture(scope="module")
def network():
    from prgflow import Estimator

    return Estimator.from_pretrained("resnet4-t2s2-large", device="cpu")


def _identity_error(h: np.ndarray) -> float:
    es, et = pair_errors(h, np.zeros((len(h), 3)))
    return float(es[0] + et[0])


@pytest.mark.parametrize("refine", [False, True])
def test_identical_ramp_gets_no_confidence(network, refine: bool) -> None:
    ramp = np.tile(np.linspace(0, 1, 128, dtype=np.float32), (128, 1))
    h, conf = network.estimate_with_confidence(ramp, ramp, refine=refine)
    assert _identity_error(h) > 2.0  # wrong (27 % zoom in the report) ...
    assert conf[0] < 0.5  # ... and no longer trusted (was 1.0)


def test_identical_blurred_patch_network_estimate_is_not_trusted(network, image: np.ndarray) -> None:
    import cv2

    from prgflow.baselines.base import as_grey_patch

    rows, cols = image.shape[:2]
    centre = image[rows // 2 - 150 : rows // 2 + 150, cols // 2 - 150 : cols // 2 + 150]
    blur = cv2.GaussianBlur(as_grey_patch(cv2.resize(centre, (128, 128), interpolation=cv2.INTER_AREA)), (0, 0), 20)
    h, conf = network.estimate_with_confidence(blur, blur, refine=False)
    assert _identity_error(h) > 2.0, h
    assert conf[0] < 0.5, (h, conf)
    h_lk, conf_lk = network.estimate_with_confidence(blur, blur, refine=True)
    assert conf_lk[0] < 0.5 or _identity_error(h_lk) < 0.1  # refined: right, or not trusted
