"""Metrics against hand-computed truth, failures as +inf, and the paper's identity rows."""

from __future__ import annotations

import numpy as np
import pytest

from prgflow.data import frozen_set
from prgflow.errors import InputError
from prgflow.metrics import SCALE_PX, accuracy, pair_errors, summarize


def test_pair_errors_by_hand() -> None:
    truth = np.array([[0.1, 0.0, 0.0], [0.0, 0.1, 0.1]])
    pred = np.array([[0.2, 3 / 64, 4 / 64], [0.0, 0.1, 0.1]])
    e_s, e_t = pair_errors(pred, truth)
    np.testing.assert_allclose(e_s, [0.1 * 90.50966799, 0.0], rtol=1e-8)
    np.testing.assert_allclose(e_t, [5.0, 0.0], atol=1e-12)
    assert SCALE_PX == pytest.approx(np.sqrt(64**2 + 64**2))


def test_nan_prediction_is_a_failure_not_a_zero() -> None:
    truth = np.zeros((4, 3))
    pred = np.zeros((4, 3))
    pred[1] = np.nan
    s = summarize(pred, truth)
    assert s.no_estimate_rate == 0.25 and s.failure_rate == 0.25
    assert s.e_scale_mean == 0.0 and s.e_trans == 0.0  # mean over pairs with an estimate
    assert np.isinf(s.e_scale_p90)
    all_nan = summarize(np.full((3, 3), np.nan), truth[:3])
    assert np.isinf(all_nan.e_scale) and all_nan.failure_rate == 1.0


def test_summary_median_threshold_and_true_px() -> None:
    truth = np.zeros((5, 3))
    pred = np.zeros((5, 3))
    pred[:, 1] = np.array([1, 2, 3, 4, 50]) / 64.0  # e_trans = 1..4, 50 paper px
    s = summarize(pred, truth, threshold_px=10.0)
    assert s.e_trans == pytest.approx(3.0)
    assert s.e_trans_true_px == pytest.approx(3.0 * 150 / 64)
    assert s.failure_rate == pytest.approx(0.2)
    assert s.e_trans_mean == pytest.approx(12.0)


def test_accuracy_formula() -> None:
    assert accuracy(11.4, 10.3, 11.4, 10.3) == pytest.approx(0.0)
    assert accuracy(0.0, 0.0, 11.4, 10.3) == pytest.approx(100.0)
    assert accuracy(1.9, 1.5, 11.4, 10.3) == pytest.approx((1 - 3.4 / 21.7) * 100)


def test_bad_shapes() -> None:
    with pytest.raises(InputError, match=r"\[N, 3\]"):
        pair_errors(np.zeros((3, 3)), np.zeros((4, 3)))
    with pytest.raises(InputError, match=r"\[N, 3\]"):
        summarize(np.zeros(3), np.zeros(3))


@pytest.mark.parametrize("name,scale,trans", [("gamma1-clean", 11.4, 10.3), ("gamma2-clean", 22.8, 20.4)])
def test_identity_rows_match_the_paper(name: str, scale: float, trans: float) -> None:
    fs = frozen_set(name, 1000)
    s = summarize(np.zeros_like(fs.labels), fs.labels)
    assert abs(s.e_scale - scale) <= 0.4, s.e_scale
    assert abs(s.e_trans - trans) <= 0.4, s.e_trans
    # the DA set shares its labels, so its identity row is the same (paper: DA columns = clean)
    np.testing.assert_array_equal(frozen_set(name.replace("clean", "da"), 30).labels, frozen_set(name, 30).labels)
