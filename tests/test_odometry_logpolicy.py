"""Damaged logs: the sensor policies (prgflow.logpolicy), the tolerant CSV reader, and the pipeline's range policy."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from prgflow.errors import ConfigError, DataError, InputError
from prgflow.logpolicy import LogPolicy, apply_policy, increasing_subset, mag_at_imu
from prgflow.odometry import PipelineConfig, build_flow_estimator, run_odometry
from prgflow.simulation import FlightConfig, simulate_flight
from prgflow.simulation.logfiles import read_csv_rows
from prgflow.simulation.texture import TextureConfig

FAST = FlightConfig(texture=TextureConfig(metres_per_pixel=0.003, photos="procedural:4", n_procedural=3))


@pytest.fixture(scope="module")
def flight():
    return simulate_flight("line", seed=4, duration=3.5, config=FAST)


@pytest.mark.parametrize("t,dropped", [
    ([0, 1, 2, 100, 4, 5], [3]),  # a jump into the future costs one sample, not the rest of the log
    ([0, 1, 2, 0.001, 4, 5], [3]),  # a stamp cut short
    ([0, 1, 1, 2], [2]),  # a duplicate
    ([0, np.nan, 2, 3], [1]),
    ([5, 0, 1, 2, 3], [0]),
])
def test_increasing_subset_drops_only_the_strays(t, dropped):
    keep = increasing_subset(np.array(t, float))
    assert np.flatnonzero(~keep).tolist() == dropped


def test_policy_values_are_checked():
    with pytest.raises(ConfigError, match="must be one of refuse, skip, got 'hold'"):
        LogPolicy(imu="hold")
    with pytest.raises(ConfigError, match="imu_max_gap_s"):
        LogPolicy(imu_max_gap_s=0)


def test_skip_repairs_once_and_is_idempotent(flight):
    bad = dataclasses.replace(flight, gyro=flight.gyro.copy(), imu_t=flight.imu_t.copy())
    bad.gyro[50:53] = np.nan
    bad.imu_t[300:340] = np.nan  # 0.2 s of IMU lost: a gap, and NaN stamps
    keep = np.ones(len(bad.imu_t), bool)
    keep[300:340] = False
    bad.imu_t[~keep] = 0.0  # stamps read as zero: out of order
    policy = LogPolicy(imu="skip")
    with pytest.raises(InputError, match=r"gyro has 3 NaN"):
        apply_policy(bad, LogPolicy())
    fixed = apply_policy(bad, policy)
    assert fixed.issues == {"imu": {"samples_dropped": 43, "gaps_bridged": 1}}
    np.testing.assert_array_equal(fixed.imu_t, np.delete(flight.imu_t, np.r_[50:53, 300:340]))
    assert apply_policy(fixed, policy) is fixed  # a second pass finds nothing new
    assert apply_policy(flight, LogPolicy()) is flight  # an intact log is left alone


def test_imu_coverage_drops_exactly_the_uncovered_frames(flight):
    short = dataclasses.replace(flight, imu_t=flight.imu_t[:201], gyro=flight.gyro[:201], accel=flight.accel[:201],
                                mag=flight.mag[:201])  # 1.0 s of 3.5 s
    with pytest.raises(InputError, match=r"covers 0.000-1.000 s but the camera 0.000-3.500 s"):
        apply_policy(short, LogPolicy())
    fixed = apply_policy(short, LogPolicy(imu="skip"))
    n = int(np.sum(flight.cam_t <= 1.1 + 1e-12))
    assert len(fixed) == n and fixed.issues == {"imu": {"frames_dropped": len(flight) - n}}
    np.testing.assert_array_equal(fixed.load_frame(n - 1), flight.load_frame(n - 1))  # frames keep their index


def test_magnetometer_short_of_the_flight(flight):
    mag_t = flight.imu_t[:101]
    with pytest.raises(InputError, match=r"magnetometer covers 0.000-0.500 s"):
        mag_at_imu(flight.imu_t, mag_t, flight.mag[:101], flight.cam_t, LogPolicy(), "mag.csv", {})
    issues: dict = {}
    out = mag_at_imu(flight.imu_t, mag_t, flight.mag[:101], flight.cam_t, LogPolicy(imu="skip"), "mag.csv", issues)
    bare = flight.imu_t > 0.6 + 1e-12
    assert np.isnan(out[bare]).all() and np.isfinite(out[~bare]).all()


def test_csv_rows_report_bad_lines_with_their_numbers(tmp_path):
    path = tmp_path / "imu.csv"
    path.write_text("#t,a,b\n1,2,3\n2,x,3\n3,4\n4,5,6\n# a closing comment without line end")
    rows = read_csv_rows(str(path), 3)
    assert rows.stamps.tolist() == [1, 4] and rows.bad[0][0] == 3 and rows.bad[1] == (4, "expected 3 columns, got 2")
    path.write_text("1,2,3\n2,3,4\n3,4,5")  # cut: the last line has no end
    assert [n for n, _w in read_csv_rows(str(path), 3).bad] == [3]
    with pytest.raises(DataError, match=r"imu.csv:3: the file ends inside this line"):
        read_csv_rows(str(path), 3).refuse_bad("fix it")
    path.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00binary")
    with pytest.raises(DataError, match="no line is a row of 3 or more numbers"):
        read_csv_rows(str(path), 3)


def _with_range_gap(flight, t0: float, t1: float):
    r = flight.range_m.copy()
    r[(flight.range_t > t0) & (flight.range_t < t1)] = np.nan
    return dataclasses.replace(flight, range_m=r)


def test_range_policies_on_a_nan_run(flight):
    """A 1.5 s sonar gap mid-flight: refused by default; ``hold`` keeps the last height, ``skip`` lets the flow carry it."""
    log = _with_range_gap(flight, 1.5, 3.0)
    oracle = build_flow_estimator("oracle", log)
    with pytest.raises(InputError, match=r"used frames have no valid range reading within 0.5 s"):
        run_odometry(log, oracle, PipelineConfig(refine_passes=0))
    for policy in ("hold", "skip"):
        res = run_odometry(log, oracle, PipelineConfig(refine_passes=0, policy=LogPolicy(range=policy)))
        gap = np.flatnonzero(~np.r_[True, res.altitude_known])
        assert len(gap) > 3
        key = {"hold": "frames_held", "skip": "frames_unmeasured"}[policy]
        assert res.issues == {"range": {key: len(gap)}}
        z_true = np.interp(res.t, flight.gt_t, flight.gt_pos[:, 2])  # ground-truth height at the pose times
        err = np.abs(res.pos[gap, 2] - res.pos[gap[0] - 1, 2] - (z_true[gap] - z_true[gap[0] - 1]))
        if policy == "skip":  # the oracle's zoom is exact, so the flow carries the height change across the gap
            assert err.max() < 0.01
        else:
            assert np.ptp(res.pos[gap, 2]) < 0.01  # held: flat
