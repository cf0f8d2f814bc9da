"""The robustness benchmark: known truth on tiny sets, the failure arithmetic, severities, the basin, the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

from prgflow.data import AugmentConfig, augment, frozen_set, to_grey
from prgflow.errors import InputError
from prgflow.evaluation.robustness import (
    BASIN_PX,
    Condition,
    RobustnessConfig,
    basin_radius,
    basin_share,
    basin_starts,
    build_condition,
    camera_noise_at,
    camera_noise_set,
    curves,
    degrade_pair,
    failure_rates,
    measure_basin,
    plan,
    run_robustness,
)
from prgflow.metrics import SCALE_PX, TRANS_PX, pair_errors, summarize

N = 6


def fake_predictor(calls: list | None = None):
    """Oracle (the labels), identity (zeros), far (8.5 px off in both components) and far+lk (the labels)."""
    far = np.array([8.5 / SCALE_PX, 8.5 / TRANS_PX, 0.0])

    def predict(method: str, fs):
        if calls is not None:
            calls.append((method, fs.name))
        table = {"oracle": fs.labels, "identity": np.zeros_like(fs.labels), "far": fs.labels + far, "far+lk": fs.labels}
        return np.array(table[method], float), 1.0, 2.0

    return predict


def test_failure_rates_on_hand_made_errors() -> None:
    e_s = np.array([0.0, 1.9, 2.1, 5.0, np.inf])
    e_t = np.array([3.0, 0.0, 0.0, 1.0, np.inf])
    r = failure_rates(e_s, e_t, 2.0)
    assert r == {"fail_scale": pytest.approx(3 / 5), "fail_trans": pytest.approx(2 / 5), "fail_either": pytest.approx(4 / 5)}
    assert failure_rates(e_s, e_t, 10.0)["fail_either"] == pytest.approx(1 / 5)  # only the missing estimate


def test_basin_share_counts_both_components_and_missing_estimates() -> None:
    truth = np.zeros((4, 3))
    pred = np.array([[7.9 / SCALE_PX, 7.9 / TRANS_PX, 0], [8.1 / SCALE_PX, 0, 0], [0, 0, 8.1 / TRANS_PX], [np.nan] * 3])
    assert basin_share(pred, truth, 8.0) == pytest.approx(1 / 4)
    assert basin_share(pred, truth, 9.0) == pytest.approx(3 / 4)


def test_oracle_and_identity_on_clean_pairs() -> None:
    cfg = RobustnessConfig(methods=("oracle", "identity"), sets=("gamma1-clean", "flight-clean"), n=N)
    rows = run_robustness(cfg, predict=fake_predictor())
    assert [(r["method"], r["set"]) for r in rows] == [
        ("oracle", "gamma1-clean"), ("identity", "gamma1-clean"), ("oracle", "flight-clean"), ("identity", "flight-clean")]
    oracle = rows[0]
    assert oracle["e_scale"] == 0 and oracle["e_trans"] == 0 and oracle["e_scale_mean"] == 0
    assert oracle["fail_scale"] == oracle["fail_trans"] == oracle["fail_either"] == oracle["failure_rate_sum_10px"] == 0
    assert oracle["basin_share"] == 1 and oracle["accuracy"] == pytest.approx(100)
    labels = frozen_set("gamma1-clean", N).labels
    e_s, e_t = pair_errors(np.zeros_like(labels), labels)
    ident = rows[1]
    assert ident["e_scale"] == pytest.approx(summarize(np.zeros_like(labels), labels).e_scale)
    assert ident["fail_either"] == pytest.approx(np.mean((e_s > 2) | (e_t > 2)))
    assert ident["basin_share"] == pytest.approx(np.mean((e_s <= BASIN_PX) & (e_t <= BASIN_PX)))
    assert ident["accuracy"] == pytest.approx(0)


def test_refined_rows_report_the_basin_of_their_start() -> None:
    calls: list = []
    cfg = RobustnessConfig(methods=("far+lk",), sets=("gamma1-clean",), n=N)
    (row,) = run_robustness(cfg, predict=fake_predictor(calls))
    assert row["fail_either"] == 0 and row["basin_of"] == "far"
    assert row["basin_share"] == 0  # 8.5 px off in both components: outside the 8 px basin
    assert [c[0] for c in calls] == ["far+lk", "far"]


def test_cached_rows_are_reused_and_new_rows_reported() -> None:
    cfg = RobustnessConfig(methods=("oracle", "identity"), sets=("gamma1-clean",), n=N)
    first = run_robustness(cfg, predict=fake_predictor())
    calls, seen = [], []
    again = run_robustness(cfg, predict=fake_predictor(calls), cached={first[0]["key"]: first[0]}, on_row=seen.append)
    assert again == first
    assert [c[0] for c in calls] == ["identity"] and [r["method"] for r in seen] == ["identity"]


def test_severity_zero_is_the_clean_set() -> None:
    clean = build_condition(Condition("gamma1", "clean"), N)
    ref = frozen_set("gamma1-clean", N)
    assert np.array_equal(clean.p2, ref.p2) and np.array_equal(clean.labels, ref.labels)
    assert Condition("gamma2", "da", 0.0).canonical() == Condition("gamma2", "clean", 0.0)
    da0 = frozen_set.__wrapped__("gamma1-da", N, da_strength=0.0)
    assert np.array_equal(da0.p1, ref.p1) and np.array_equal(da0.p2, ref.p2)
    cam0 = camera_noise_set(ref, 0.0)
    assert np.array_equal(to_grey(cam0.p2), to_grey(ref.p2)) and np.array_equal(cam0.labels, ref.labels)


def test_da_severity_scales_the_paper_ranges() -> None:
    # a flat grey image: contrast, hue and saturation leave it flat, so what varies is the noise, sigma = 20 k
    flat = np.full((96, 96, 3), 128, np.uint8)
    for k in (0.5, 1.0, 1.5):
        out = augment(flat, np.random.default_rng(1), AugmentConfig(strength=k)).astype(float)
        assert out.std() == pytest.approx(20 * k, rel=0.05)
        assert abs(out.mean() - 128) <= 20 * k * 1.1 + 5  # brightness +-20 k, gamma 1 +- 0.1 k
    # the frozen DA set at severity 1 is the standard DA set; stronger severities move the pixels further
    d = {k: np.abs(build_condition(Condition("gamma1", "da", k), N).p2.astype(float) - frozen_set("gamma1-clean", N).p2).mean()
         for k in (0.5, 1.0, 1.5)}
    assert np.array_equal(build_condition(Condition("gamma1", "da", 1.0), N).p2, frozen_set("gamma1-da", N).p2)
    assert 0 < d[0.5] < d[1.0] < d[1.5]


def test_camera_noise_scales_the_flight_camera() -> None:
    half = camera_noise_at(0.5)
    assert half.read_noise_grey == pytest.approx(1.5) and half.defocus_sigma_px == pytest.approx(0.4)
    assert half.exposure_s == pytest.approx(0.002) and half.motion_blur_samples == 3
    flat = np.full((128, 128), 100, np.uint8)
    for k in (1.0, 1.5):
        noise = camera_noise_at(k)
        a, _ = degrade_pair(flat, flat, np.zeros(3), noise, np.random.default_rng(3))
        gain = a.mean() / 100
        # read noise plus shot noise of the (gained) signal: var = r^2 + g * signal
        assert a.std() == pytest.approx(np.sqrt(noise.read_noise_grey**2 + noise.shot_noise_gain * 100 * gain), rel=0.1)


def test_plan_dedups_and_rejects_bad_input() -> None:
    cfg = RobustnessConfig(sets=("gamma1-clean", "gamma1-da"), severities=(0.0, 0.5, 1.0), camera_noise=True)
    assert [c.label for c in plan(cfg)] == ["gamma1-clean", "gamma1-da@0.5", "gamma1-da", "gamma1-camera@0.5", "gamma1-camera"]
    with pytest.raises(InputError, match="severity"):
        plan(RobustnessConfig(severities=(2.0,)))
    with pytest.raises(InputError, match="unknown set 'gamma3-da'"):
        plan(RobustnessConfig(sets=("gamma3-da",)))


def test_curves_put_the_clean_set_at_severity_zero() -> None:
    cfg = RobustnessConfig(methods=("identity",), sets=("gamma1-da",), severities=(0.0, 1.0), n=N)
    rows = run_robustness(cfg, predict=fake_predictor())
    (c,) = curves(rows)
    assert c.severity == (0.0, 1.0) and c.perturbation == "da"
    assert c.fail_either[0] == rows[0]["fail_either"]  # the clean row


def test_lucas_kanade_basin_known_truth() -> None:
    fs = frozen_set("gamma1-clean", 4)
    starts = basin_starts(fs.labels, 5.0, np.random.default_rng(0))
    e_s, e_t = pair_errors(starts, fs.labels)
    assert e_s == pytest.approx(5.0) and e_t == pytest.approx(5.0)
    curve = measure_basin(fs, (0.0, 40.0))
    assert curve[0]["converged"] == 1.0 and curve[1]["converged"] <= 0.5
    assert basin_radius([{"radius_px": 2, "converged": 1.0}, {"radius_px": 8, "converged": 0.96},
                         {"radius_px": 10, "converged": 0.9}, {"radius_px": 12, "converged": 0.97}]) == 8


def test_cli_smoke(tmp_path, capsys) -> None:
    from prgflow.cli.main import main

    out, md, png = tmp_path / "r.json", tmp_path / "r.md", tmp_path / "r.png"
    argv = ["bench", "robustness", "--n", "4", "--baselines", "identity,orb", "--sets", "gamma1-clean,gamma1-da",
            "--severity", "0,0.5,1", "--camera-noise", "--json", str(out), "--md", str(md), "--plot", str(png)]
    assert main(argv) == 0
    doc = json.loads(out.read_text())
    rows = doc["rows"]
    assert len(rows) == 2 * 5  # methods x (clean, DA 0.5, DA 1, camera 0.5, camera 1)
    ident = next(r for r in rows if r["method"] == "identity" and r["set"] == "gamma1-da")
    labels = frozen_set("gamma1-da", 4).labels
    assert ident["e_scale"] == pytest.approx(summarize(np.zeros_like(labels), labels).e_scale)
    assert {"fail_scale", "fail_trans", "fail_either", "basin_share", "ms_per_pair"} <= set(ident)
    text = md.read_text()
    assert "### gamma1-clean" in text and "### gamma1-camera" in text and "against severity" in text
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    capsys.readouterr()
    assert main(argv) == 0  # resumed: nothing left to compute
    assert "resuming: 10 rows" in capsys.readouterr().err


@pytest.mark.parametrize("extra,message", [
    (["--baselines", "sift9"], "--baselines: unknown classical baseline or estimator 'sift9'"),
    (["--estimators", "nosuch+lk"], "--estimators: cannot refine 'nosuch'"),
    (["--baselines", ""], "no method to run"),
    (["--severity", "2"], "--severity: severity [2.0]"),
    (["--severity", "one"], "--severity 'one'"),
    (["--sets", "gamma1-noisy"], "--sets: unknown set 'gamma1-noisy'"),
])
def test_cli_rejects_bad_input_in_one_line(extra, message, capsys) -> None:
    from prgflow.cli.main import main

    assert main(["bench", "robustness", "--n", "2", *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1 and err.startswith("prgflow bench")


def test_cli_checks_output_paths_before_work(tmp_path, capsys) -> None:
    from prgflow.cli.main import main

    assert main(["bench", "robustness", "--n", "2", "--baselines", "identity", "--json", str(tmp_path)]) == 2
    assert "is a folder" in capsys.readouterr().err
    bad = tmp_path / "old.json"
    bad.write_text("[1, 2]")
    assert main(["bench", "robustness", "--n", "2", "--baselines", "identity", "--json", str(bad)]) == 2
    assert "not a robustness result" in capsys.readouterr().err
