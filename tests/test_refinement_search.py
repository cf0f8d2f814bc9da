"""The refinement's global start search (masked ZNCC over zooms and shifts) and its hue-invariant channel."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from prgflow.data import build_source, synthesize_pair
from prgflow.metrics import pair_errors
from prgflow.refinement.hybrid import HybridConfig, RefinedEstimator, alignment_patches
from prgflow.refinement.lucas_kanade import _Prepared
from prgflow.refinement.search import SearchConfig, _Template, masked_zncc, search_starts


@pytest.fixture(scope="module")
def image() -> np.ndarray:
    return build_source("embedded:test").load(0)  # chelsea.png, a textured RGB photograph


class _Constant:
    def __init__(self, h) -> None:
        self.h = np.asarray(h, float)

    def estimate(self, p1, p2):
        return np.tile(self.h, (len(p1), 1))


def _zncc_direct(t: np.ndarray, img: np.ndarray, mask: np.ndarray, d: tuple[int, int]) -> float:
    """ZNCC of ``t(x)`` and ``img(x + d)`` over the pixels where both exist, by definition."""
    n, m = t.shape[0], img.shape[0]
    ys, xs = np.mgrid[0:n, 0:n]
    yy, xx = ys + d[1], xs + d[0]
    inside = (yy >= 0) & (yy < m) & (xx >= 0) & (xx < m)
    a = t[inside]
    b = img[yy[inside], xx[inside]]
    keep = mask[yy[inside], xx[inside]] > 0
    a, b = a[keep], b[keep]
    a, b = a - a.mean(), b - b.mean()
    return float((a * b).sum() / np.sqrt((a * a).sum() * (b * b).sum()))


def test_masked_zncc_equals_the_definition_at_every_shift_tried() -> None:
    rng = np.random.default_rng(3)
    t = rng.normal(size=(16, 16))
    img = rng.normal(size=(24, 24))
    mask = np.zeros((24, 24))
    mask[2:21, 1:23] = 1.0
    score = masked_zncc(_Template(t), img * mask, mask, min_count=40)
    size = score.shape[0]
    for d in [(0, 0), (3, -2), (-5, 4), (7, 7), (-10, 1), (6, -3)]:
        got = score[d[1] % size, d[0] % size]
        want = _zncc_direct(t, img, mask, d)
        assert got == pytest.approx(want, abs=1e-9), d
    # a shift whose overlap is below min_count is left out
    assert score[(-15) % size, (-15) % size] == -2.0


def test_masked_zncc_peaks_at_the_true_shift() -> None:
    rng = np.random.default_rng(4)
    big = cv2.GaussianBlur(rng.normal(size=(64, 64)), (0, 0), 1.5)
    t = big[10:42, 20:52]  # t(x) = big(x + (20, 10))
    score = masked_zncc(_Template(t), big, np.ones_like(big), min_count=200)
    iy, ix = np.unravel_index(np.argmax(score), score.shape)
    assert (ix, iy) == (20, 10) and score[iy, ix] == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize("truth", [
    [-0.40, 0.30, -0.25],  # gamma2 sized: zoom 0.6, 45 / 37 px of shift
    [0.45, -0.35, 0.10],
    [0.25, 0.25, -0.30],
])
def test_search_lands_a_large_warp_inside_the_refinement_basin(image: np.ndarray, truth) -> None:
    truth = np.array(truth)
    p1, p2 = synthesize_pair(image, truth, (60, 0))
    g1, g2 = (cv2.cvtColor(p, cv2.COLOR_RGB2GRAY) for p in (p1, p2))
    pp = _Prepared(g1, g2, 1.0)
    cfg = SearchConfig()
    lev = pp.level(cfg.level)
    starts = search_starts(lev.T, lev.I, lev.c, lev.f, cfg)
    assert len(starts) == cfg.starts and starts[0].score >= starts[-1].score
    es, et = pair_errors(starts[0].h[None], truth[None])
    assert es[0] <= 8 and et[0] <= 8  # the basin of docs/robustness.md, in paper px
    # and the refined estimator, from a start far outside that basin, recovers it to sub-pixel accuracy
    res = RefinedEstimator(_Constant([0.0, 0.0, 0.0]), "zero+lk", batched=True).estimate_with_score(g1, g2)
    es, et = pair_errors(res.h, truth[None])
    assert es[0] < 0.3 and et[0] < 0.3 and res.source[0].startswith("search")
    # without the search, the same start fails: the search is what rescued it
    off = RefinedEstimator(_Constant([0.0, 0.0, 0.0]), "zero+lk", batched=True, config=HybridConfig(search=None))
    es, et = pair_errors(off.estimate_with_score(g1, g2).h, truth[None])
    assert max(es[0], et[0]) > 2


def _rotate_hue(rgb: np.ndarray, degrees: float) -> np.ndarray:
    hsv = cv2.cvtColor(rgb.astype(np.float32) / 255.0, cv2.COLOR_RGB2HSV)
    hsv[..., 0] = np.mod(hsv[..., 0] + degrees, 360.0)
    return np.clip(np.round(cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB) * 255.0), 0, 255).astype(np.uint8)


def test_the_value_channel_is_unchanged_by_a_hue_rotation(image: np.ndarray) -> None:
    p1, _ = synthesize_pair(image, np.zeros(3), (60, 0))
    turned = _rotate_hue(p1, 180.0)
    v, v_turned = alignment_patches(p1, turned, "value")
    assert np.abs(v.astype(int) - v_turned.astype(int)).max() <= 1  # rounding only
    luma, luma_turned = alignment_patches(p1, turned, "luma")
    assert np.abs(luma.astype(int) - luma_turned.astype(int)).mean() > 5  # luma is not
    grey = cv2.cvtColor(p1, cv2.COLOR_RGB2GRAY)
    assert (alignment_patches(grey, grey, "value")[0][0] == grey).all()  # a grey patch is its own value
    with pytest.raises(Exception, match="alignment channel"):
        alignment_patches(p1, p1, "hue")


def _colourful(seed: int = 5) -> np.ndarray:
    """A saturated 400 x 400 RGB image: smooth random hues over a textured value channel."""
    rng = np.random.default_rng(seed)
    hue = cv2.GaussianBlur(rng.uniform(0, 360, (400, 400)).astype(np.float32), (0, 0), 12)
    hue = (hue - hue.min()) / (np.ptp(hue) + 1e-6) * 720.0 % 360.0
    val = cv2.GaussianBlur(rng.uniform(0.2, 1.0, (400, 400)).astype(np.float32), (0, 0), 2.0)
    val = (val - val.min()) / (np.ptp(val) + 1e-6) * 0.8 + 0.2
    hsv = np.stack([hue, np.ones_like(hue), val], axis=-1)
    return np.clip(np.round(cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB) * 255.0), 0, 255).astype(np.uint8)


def test_refinement_aligns_a_hue_rotated_pair_on_the_value_channel() -> None:
    truth = np.array([0.08, -0.06, 0.05])
    p1, p2 = synthesize_pair(_colourful(), truth, (50, 50))
    p2 = _rotate_hue(p2, 150.0)
    start = truth + np.array([0.03, 0.02, -0.02])  # inside the basin
    value = RefinedEstimator(_Constant(start), "c+lk", batched=True).estimate_with_score(p1, p2)
    es, et = pair_errors(value.h, truth[None])
    assert es[0] < 0.5 and et[0] < 0.5 and value.zncc[0] > 0.9
    luma = RefinedEstimator(_Constant(start), "c+lk", batched=True, config=HybridConfig(align_channel="luma"))
    assert luma.estimate_with_score(p1, p2).zncc[0] < value.zncc[0] - 0.1  # luma no longer correlates as well
