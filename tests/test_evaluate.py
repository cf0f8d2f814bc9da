"""The one evaluation (prgflow.evaluation.evaluate): known truth, the per-kind input rules, and pinned numbers.

The pinned numbers were recorded from the loops ``evaluate`` replaced (``prgflow eval`` before the
change, the same values bit for bit after it, on one host; other instruction sets move them in the last digits): a
change that moves them fails here.
"""

from __future__ import annotations

import json
from dataclasses import fields

import numpy as np
import pytest

from prgflow.data.frozen import frozen_set
from prgflow.errors import InputError
from prgflow.estimators.protocol import EstimatorCard
from prgflow.evaluation.evaluate import EvalRow, evaluate, predict, predict_patches
from prgflow.evaluation.report import evaluate_named_model
from prgflow.metrics import ErrorSummary, summarize


class Recorder:
    """A fake estimator of any kind: answers ``answer(p1)`` and remembers every batch it was given."""

    def __init__(self, kind: str, grey: bool = True, answer=None, starts: str | None = None) -> None:
        self.name = f"fake-{kind}"
        self.card = EstimatorCard(self.name, kind, "a fake", grey=grey)
        self.calls: list[tuple[np.ndarray, np.ndarray]] = []
        self.answer = answer or (lambda p1: np.zeros((len(p1), 3)))
        if starts is not None:
            self.estimate_with_starts = lambda p1, p2: (self.estimate(p1, p2), np.array([starts] * len(p1), object))

    def estimate(self, p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
        self.calls.append((p1, p2))
        return self.answer(p1)


def test_the_identity_scores_the_identity_errors_and_rows_keep_their_order() -> None:
    fs = frozen_set("gamma2-da", 16)
    rows = evaluate("identity", ["gamma1-clean", fs], n=10, progress=False)
    assert [(r.set, r.n) for r in rows] == [("gamma1-clean", 10), ("gamma2-da", 16)]  # a FrozenSet is used as given
    assert rows[1].summary() == summarize(np.zeros_like(fs.labels), fs.labels)
    assert rows[0].model == "identity" and rows[0].ms_per_pair >= 0 and rows[0].ms_wall_per_pair > 0


def test_each_kind_is_fed_by_its_rule() -> None:
    fs = frozen_set("gamma1-da", 5)
    grey1, grey2 = fs.inputs(grey=True)
    for kind in ("network", "runtime"):  # the set's OpenCV luma, rounded to uint8
        est = Recorder(kind)
        evaluate(est, [fs], progress=False)
        (p1, p2), = est.calls
        assert p1.dtype == np.uint8 and np.array_equal(p1, grey1) and np.array_equal(p2, grey2)
    rgb_network = Recorder("runtime", grey=False)
    evaluate(rgb_network, [fs], progress=False)
    assert np.array_equal(rgb_network.calls[0][0], fs.p1)
    for kind in ("classical", "refined"):  # the set's own RGB pixels
        est = Recorder(kind)
        evaluate(est, [fs], progress=False)
        assert np.array_equal(est.calls[0][0], fs.p1) and np.array_equal(est.calls[0][1], fs.p2)


def test_batches_and_one_pair_per_call() -> None:
    fs = frozen_set("gamma1-clean", 11)
    est = Recorder("classical", answer=lambda p1: np.full((len(p1), 3), 0.01))
    evaluate(est, [fs], batch=4, progress=False)
    assert [len(c[0]) for c in est.calls] == [4, 4, 3]
    est.calls.clear()
    (row,) = evaluate(est, [fs], batch=4, one_pair_per_call=True, progress=False)
    assert [len(c[0]) for c in est.calls] == [1] * 11 and row.n == 11
    with pytest.raises(InputError, match="batch"):
        evaluate(est, [fs], batch=0, progress=False)
    with pytest.raises(InputError, match="PairEstimator"):
        evaluate(object(), [fs], progress=False)


def test_labels_give_zero_error_and_nan_rows_count_as_failures() -> None:
    fs = frozen_set("gamma2-clean", 8)

    def half_missing(p1):
        h = fs.labels[: len(p1)].copy()  # one batch holds the whole set
        h[::2] = np.nan
        return h

    (row,) = evaluate(Recorder("classical", answer=half_missing), [fs], progress=False)
    assert row.no_estimate_rate == 0.5 and row.failure_rate == 0.5
    assert row.e_scale_mean == 0.0 and row.e_trans_mean == 0.0  # the means are over the pairs with an estimate


def test_start_shares_of_a_refined_estimator() -> None:
    fs = frozen_set("gamma1-clean", 6)
    (row,) = evaluate(Recorder("refined", starts="search"), [fs], progress=False)
    assert row.start_share == {"search": 1.0}
    (row,) = evaluate(Recorder("classical"), [fs], progress=False)
    assert row.start_share is None and "start_share" not in row.as_dict()


def test_rows_carry_every_metric_and_drop_timing_on_request() -> None:
    names = {f.name for f in fields(EvalRow)}
    assert {f.name for f in fields(ErrorSummary)} <= names
    (row,) = evaluate("identity", ["gamma1-clean"], n=4, progress=False)
    d = row.as_dict()
    assert list(d)[:6] == ["model", "set", "gamma", "da", "source", "n"] and "ms_wall_per_pair" in d
    assert "ms_per_pair" not in row.as_dict(timing=False) and json.dumps(row.as_dict())


def test_per_image_rows_follow_their_set() -> None:
    rows = evaluate("identity", ["gamma1-clean"], n=12, per_image=True, progress=False)
    fs = frozen_set("gamma1-clean", 12)
    assert rows[0].image is None and [r.image for r in rows[1:]] == list(fs.image_names)
    assert sum(r.n for r in rows[1:]) == 12 and rows[1].ms_per_pair is None


def test_a_network_in_batches_runs_its_module_and_one_pair_per_call_its_estimate() -> None:
    from prgflow.estimators import create_estimator

    est = create_estimator("vanilla4-t2s2-small-half", presmooth=False)
    fs = frozen_set("gamma1-clean", 6)
    g1, g2 = fs.inputs(grey=True)
    batched = predict(est, fs)
    assert np.array_equal(batched.h, predict_patches(est.model, g1, g2)[:, :3])
    smoothing = create_estimator("vanilla4-t2s2-small-half")  # pre-smoothing lives in estimate: batches use it
    assert np.array_equal(predict(smoothing, fs).h, smoothing.estimate(g1, g2))
    single = predict(est, fs, one_pair_per_call=True)
    assert np.array_equal(single.h, np.concatenate([est.estimate(g1[i : i + 1], g2[i : i + 1]) for i in range(6)]))
    assert np.allclose(single.h, batched.h, atol=1e-4)  # the same network; the two paths differ in the last bits


# (estimator, set, n) -> (E_scale, E_trans, failure rate, start shares), as `prgflow eval` gave them before the
# one evaluation existed; medians in paper px
PINNED = {
    ("resnet4-t2s2-small", "gamma1-clean", 24): (3.2799726815633665, 2.334665063603518, 0.2916666666666667, None),
    ("resnet4-t2s2-small", "gamma2-da", 24): (16.70202493106021, 9.920673439984316, 0.875, None),
    ("vanilla4-t2s2-small-half", "gamma1-da", 24): (1.6968026869251434, 1.9209717308177336, 0.25, None),
    ("orb", "gamma1-clean", 12): (0.2027926223127683, 0.059362430325795114, 0.0, None),
    ("orb", "gamma1-clean", 50): (0.2206533797258906, 0.060386350398831556, 0.08, None),
    ("resnet4-t2s2-small+lk", "gamma2-da", 4): (0.16025334999489815, 0.1872565375664039, 0.0,
                                                 {"inner": 0.25, "search": 0.5, "search-unrefined": 0.25}),
}


@pytest.mark.parametrize("key", list(PINNED), ids=lambda k: f"{k[0]}-{k[1]}-n{k[2]}")
def test_pinned_numbers_of_prgflow_eval(key) -> None:
    name, set_name, n = key
    e_scale, e_trans, fail, share = PINNED[key]
    # the networks as trained, and the refinement without its denoising: pre-smoothing (tests/test_presmooth.py) and
    # the denoising (tests/test_denoise.py) came after these were recorded
    if name.endswith("+lk"):
        from prgflow.estimators import create_estimator
        from prgflow.evaluation.evaluate import evaluate
        from prgflow.refinement import HybridConfig

        est = create_estimator(name, presmooth=False, refine_config=HybridConfig(denoise=None))
        (row,) = [r.as_dict() for r in evaluate(est, (set_name,), n=n)]
    else:
        (row,) = evaluate_named_model(name, sets=(set_name,), n=n, presmooth=False)
    # float32 convolutions differ in their last bits between instruction sets (AVX2 against AVX-512 moved these
    # medians by up to 1.5e-5 relative); a change of method moves them by far more
    assert row["e_scale"] == pytest.approx(e_scale, rel=1e-4)
    assert row["e_trans"] == pytest.approx(e_trans, rel=1e-4)
    assert row["failure_rate"] == fail and row.get("start_share") == share
