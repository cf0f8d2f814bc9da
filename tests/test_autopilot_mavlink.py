"""``prgflow stream``: OPTICAL_FLOW_RAD fields against the simulated truth, and the same fields over a loopback UDP link."""

import dataclasses
import time

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from prgflow.autopilot import (
    distance_sensor_fields,
    integrate_rate,
    optical_flow_rad_fields,
    px4_flow_rotation,
    quality_from_confidence,
    sensor_yaw_in_body_frd,
)
from prgflow.autopilot.mavlink_out import open_link, parse_address, stream
from prgflow.cli.main import main
from prgflow.errors import ConfigError
from prgflow.odometry.flow_estimators import build_flow_estimator
from prgflow.odometry.oracle import camera_poses_at
from prgflow.odometry.pipeline import PipelineConfig, run_odometry
from prgflow.simulation import simulate_flight
from prgflow.simulation.camera import DOWNWARD_B_T_C

mavutil = pytest.importorskip("pymavlink.mavutil")  # a third-party extra (prgflow[mavlink]), not our module

FLIGHT = dict(trajectory="line", seed=0, duration=4.0)  # accelerates to ~0.9 m/s, tilting: flow and rotation
CONFIG = PipelineConfig()


@pytest.fixture(scope="module")
def flight():
    log = simulate_flight(FLIGHT["trajectory"], seed=FLIGHT["seed"], duration=FLIGHT["duration"])
    result = run_odometry(log, build_flow_estimator("oracle", log), CONFIG)
    flow = optical_flow_rad_fields(result, log, CONFIG, time_origin_s=float(log.cam_t[0]))
    return log, result, flow


def _truth(log, t):
    """True camera velocity (frame-1 camera coords), rotation vector of C0_R_C1, centre flow (MAVLink rad), depth."""
    T = camera_poses_at(log, t)
    dt = np.diff(t)
    v_C = np.einsum("nji,nj->ni", T[1:, :3, :3], T[1:, :3, 3] - T[:-1, :3, 3]) / dt[:, None]
    rotvec = Rotation.from_matrix(np.einsum("nji,njk->nik", T[:-1, :3, :3], T[1:, :3, :3])).as_rotvec()
    # the floor point (z = 0) on frame 0's optical axis, seen in frame 1
    axis0, c0 = T[:-1, :3, 2], T[:-1, :3, 3]
    X = c0 - (c0[:, 2] / axis0[:, 2])[:, None] * axis0
    X1 = np.einsum("nji,nj->ni", T[1:, :3, :3], X - T[1:, :3, 3])
    K = log.K
    du, dv = K[0, 0] * X1[:, 0] / X1[:, 2], K[1, 1] * X1[:, 1] / X1[:, 2]  # principal point -> here, px
    centre = np.stack([dv / K[1, 1], -du / K[0, 0]], axis=1)  # MAVLink: integrated_x = +dv/fy, integrated_y = -du/fx
    depth1 = T[1:, 2, 3] / -T[1:, 2, 2]  # floor depth along frame 1's optical axis
    return v_C, rotvec, centre, depth1


# ---- (a) the math against the simulated truth ------------------------------------------------------------------


def test_integrate_rate_is_exact_for_piecewise_linear_rates():
    t = np.array([0.0, 0.1, 0.25, 0.4])
    rate = np.array([[1.0, 0.0], [3.0, -1.0], [0.0, 2.0], [1.0, 1.0]])
    # a hand-computed piece: [0.05, 0.3]: segment 0 from 0.05 (rate 2 -> 3), segment 1, segment 2 to 0.3
    t0, t1 = np.array([0.05, 0.0, 0.4]), np.array([0.3, 0.4, 0.5])
    got = integrate_rate(t, rate, t0, t1)
    seg0 = 0.05 * (2.0 + 3.0) / 2
    seg1 = 0.15 * (3.0 + 0.0) / 2
    r_03 = 0.0 + (1.0 - 0.0) * (0.05 / 0.15)
    seg2 = 0.05 * (0.0 + r_03) / 2
    assert got[0, 0] == pytest.approx(seg0 + seg1 + seg2, abs=1e-12)
    assert got[1, 0] == pytest.approx(0.1 * 2.0 + 0.15 * 1.5 + 0.15 * 0.5, abs=1e-12)
    assert got[1, 1] == pytest.approx(0.1 * -0.5 + 0.15 * 0.5 + 0.15 * 1.5, abs=1e-12)
    assert got[2] == pytest.approx([0.1, 0.1], abs=1e-12)  # past the last sample the last rate is held


def test_gyro_integral_is_the_true_rotation_in_the_camera_frame(flight):
    log, result, flow = flight
    _, rotvec, _, _ = _truth(log, result.t)
    gyro = np.stack([flow.integrated_xgyro, flow.integrated_ygyro, flow.integrated_zgyro], axis=1)
    assert np.abs(rotvec).max() > 5e-3  # the flight does rotate
    # the simulated gyro carries its turn-on bias (sigma 5 mrad/s per axis) and white noise: 44 ms of it is < 1 mrad
    assert np.abs(gyro - rotvec).max() < 1e-3
    # with the true bias removed only noise and the small-angle approximation remain
    bias_C = integrate_rate(log.gt_t, log.meta["gt_gyro_bias"], result.t[:-1], result.t[1:]) @ log.B_T_C[:3, :3]
    assert np.abs(gyro - bias_C - rotvec).max() < 1e-4


def test_raw_flow_is_the_image_motion_of_the_flow_field_centre(flight):
    """Sign and scale of rotation and translation together, against a projection of the true floor point."""
    log, result, flow = flight
    _, rotvec, centre, _ = _truth(log, result.t)
    raw = np.stack([flow.integrated_x, flow.integrated_y], axis=1)
    assert np.abs(centre).max() > 0.02  # ~0.9 m/s at ~1.2 m: tens of mrad per pair
    assert np.abs(raw - centre).max() < 2e-4
    assert np.abs(raw - rotvec[:, :2]).max() > 0.01  # it is not the rotation alone


def test_compensated_flow_times_distance_is_the_true_camera_velocity(flight):
    log, result, flow = flight
    v_true, _, _, depth = _truth(log, result.t)
    dt = flow.integration_time_us * 1e-6
    assert np.all(flow.distance > 0) and np.abs(flow.distance - depth).max() < 0.1  # sonar noise, 20 Hz, gated
    # PX4 EKF2's inversion (flow - gyro) * range / dt, in the sensor frame
    v_x = (flow.integrated_y - flow.integrated_ygyro) * flow.distance / dt
    v_y = -(flow.integrated_x - flow.integrated_xgyro) * flow.distance / dt
    err = np.hypot(v_x - v_true[:, 0], v_y - v_true[:, 1])
    speed = np.hypot(v_true[:, 0], v_true[:, 1])
    assert speed.max() > 0.7
    assert np.all(err < 0.02 + 0.06 * speed)  # gyro bias (~5 mm/s) + altimeter error (a few %)
    assert np.median(err) < 0.02


def test_time_fields_and_quality_without_confidence(flight):
    log, result, _ = flight
    result = dataclasses.replace(result, confidence=None)
    flow = optical_flow_rad_fields(result, log, CONFIG, time_origin_s=float(log.cam_t[0]))
    assert len(flow) == len(result.t) - 1
    np.testing.assert_array_equal(flow.time_usec, np.rint((result.t[1:] - log.cam_t[0]) * 1e6).astype(np.uint64))
    np.testing.assert_array_equal(flow.integration_time_us, np.full(len(flow), 44444))  # 4 frames at 90 Hz
    # the age points at a real, valid sonar reading (20 Hz) no older than the altimeter's hold limit
    age = flow.time_delta_distance_us * 1e-6
    sampled = result.t[1:] - age
    assert np.all(age <= CONFIG.altimeter.max_hold_s) and np.median(age) <= 0.05
    assert np.abs(sampled[:, None] - log.range_t[None, :]).min(axis=1).max() < 1e-6
    assert np.all(flow.quality == 255) and not result.failed.any()  # confidence None: full quality where estimated


class _Failing:
    """The oracle, but no estimate on every third pair."""

    name = "oracle-failing"
    estimates_zoom = True

    def __init__(self, log):
        self.inner = build_flow_estimator("oracle", log)

    def estimate_pairs(self, pairs):
        h = self.inner.estimate_pairs(pairs)
        h[[p.i0 // CONFIG.every % 3 == 1 for p in pairs]] = np.nan
        return h


def test_failed_pairs_have_quality_zero_and_no_flow(flight):
    log, result_ok, flow_ok = flight
    result = run_odometry(log, _Failing(log), CONFIG)
    flow = optical_flow_rad_fields(result, log, CONFIG, time_origin_s=float(log.cam_t[0]))
    bad = np.arange(len(flow)) % 3 == 1
    np.testing.assert_array_equal(result.failed, bad)
    assert np.all(flow.quality[bad] == 0)
    np.testing.assert_array_equal(flow.quality[~bad], quality_from_confidence(result.confidence, bad)[~bad])
    flow_none = optical_flow_rad_fields(dataclasses.replace(result, confidence=None), log, CONFIG)
    assert np.all(flow_none.quality[bad] == 0) and np.all(flow_none.quality[~bad] == 255)
    assert np.all(flow.integrated_x[bad] == 0) and np.all(flow.integrated_y[bad] == 0)
    assert np.all(flow.integrated_zgyro[bad] != 0)  # the gyro still measured
    np.testing.assert_allclose(flow.integrated_xgyro, flow_ok.integrated_xgyro)


def test_quality_follows_the_confidence(flight):
    log, result, _ = flight
    conf = np.linspace(0.0, 1.0, len(result.failed))
    conf[3] = np.nan
    flow = optical_flow_rad_fields(dataclasses.replace(result, confidence=conf), log, CONFIG)
    expected = np.rint(255 * np.nan_to_num(conf)).astype(np.uint8)
    np.testing.assert_array_equal(flow.quality, expected)
    assert flow.quality[0] == 0 and flow.quality[-1] == 255 and flow.quality[3] == 0
    q = quality_from_confidence(np.array([1.5, -0.2, 0.5]), np.array([False, False, True]))
    np.testing.assert_array_equal(q, [255, 0, 0])  # clipped; a failed pair is 0 whatever its confidence


def test_px4_flow_rotation_of_camera_mounts():
    assert sensor_yaw_in_body_frd(DOWNWARD_B_T_C) == pytest.approx(90.0)
    assert px4_flow_rotation(DOWNWARD_B_T_C) == 2  # the simulator's camera: image x = body right -> "Yaw 90"
    aligned = np.eye(4)
    aligned[:3, :3] = np.diag([1.0, -1.0, -1.0])  # camera x forward, y right, z down = body FRD
    assert px4_flow_rotation(aligned) == 0
    forward = np.eye(4)
    forward[:3, :3] = np.array([[0.0, 0, 1], [-1, 0, 0], [0, -1, 0]])  # optical axis along body x
    assert px4_flow_rotation(forward) is None


# ---- (b) loopback: what arrives is what the math produced ------------------------------------------------------


def _receive(rx, quiet_s=0.5):
    msgs = []
    while (m := rx.recv_match(blocking=True, timeout=quiet_s)) is not None:
        msgs.append(m)
    return msgs


def test_stream_cli_over_udp_loopback(flight, tmp_path, capsys):
    log, result, flow = flight
    rx = mavutil.mavlink_connection("udpin:127.0.0.1:0", dialect="common")
    try:
        port = rx.port.getsockname()[1]
        csv_path = tmp_path / "flow.csv"
        rc = main(["stream", "--trajectory", FLIGHT["trajectory"], "--duration", str(FLIGHT["duration"]),
                   "--seed", str(FLIGHT["seed"]), "--estimator", "oracle", "--rate", "max",
                   "--mavlink", f"udpout:127.0.0.1:{port}", "--csv", str(csv_path), "--distance-sensor"])
        assert rc == 0
        msgs = _receive(rx)
    finally:
        rx.close()
    out = capsys.readouterr().out
    assert f"sent {len(flow)} OPTICAL_FLOW_RAD" in out and "SENS_FLOW_ROT=2" in out
    got = [m for m in msgs if m.get_type() == "OPTICAL_FLOW_RAD"]
    beats = [m for m in msgs if m.get_type() == "HEARTBEAT"]
    assert len(got) == len(flow) and len(beats) >= 1
    assert beats[0].autopilot == mavutil.mavlink.MAV_AUTOPILOT_INVALID
    assert beats[0].type == mavutil.mavlink.MAV_TYPE_ONBOARD_CONTROLLER
    assert all(m.get_srcSystem() == 1 and m.get_srcComponent() == mavutil.mavlink.MAV_COMP_ID_PERIPHERAL for m in got)
    for name in flow.field_names():
        sent = getattr(flow, name)
        recv = np.array([getattr(m, name) for m in got])
        if sent.dtype.kind == "f":
            np.testing.assert_array_equal(recv, sent.astype(np.float32).astype(float), err_msg=name)
        else:
            np.testing.assert_array_equal(recv, sent, err_msg=name)
    # the altimeter as DISTANCE_SENSOR (cm, body -z), one after each flow message with a valid reading
    ds = distance_sensor_fields(result, log, CONFIG.altimeter, 0, float(log.cam_t[0]))
    got_ds = [m for m in msgs if m.get_type() == "DISTANCE_SENSOR"]
    assert len(got_ds) == len(ds) > 0
    np.testing.assert_array_equal([m.current_distance for m in got_ds], ds.current_distance)
    np.testing.assert_array_equal([m.time_boot_ms for m in got_ds], ds.time_boot_ms)
    assert {m.orientation for m in got_ds} == {mavutil.mavlink.MAV_SENSOR_ROTATION_PITCH_270}
    height = log.gt_pos[:, 2][np.searchsorted(log.gt_t, result.t[1:][ds.pair])]  # body height; level-ish flight
    assert np.abs(ds.current_distance / 100 - height).max() < 0.15
    # against the truth, through the wire
    _, _, centre, _ = _truth(log, result.t)
    raw = np.array([[m.integrated_x, m.integrated_y] for m in got])
    assert np.abs(raw - centre).max() < 2e-4
    # the CSV holds the same fields
    rows = np.genfromtxt(csv_path, delimiter=",", names=True)
    assert rows.dtype.names == tuple(flow.field_names()) and len(rows) == len(flow)
    np.testing.assert_allclose(rows["integrated_x"], flow.integrated_x, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(rows["quality"], flow.quality)


def test_realtime_pacing_follows_the_log_clock(flight):
    _, _, flow = flight
    short = type(flow)(**{n: getattr(flow, n)[:12] for n in flow.field_names()})  # 12 x 44 ms = 0.53 s
    rx = mavutil.mavlink_connection("udpin:127.0.0.1:0", dialect="common")
    try:
        addr = parse_address(f"udpout:127.0.0.1:{rx.port.getsockname()[1]}")
        tx = open_link(addr)
        t0 = time.perf_counter()
        stats = stream(tx, short, "realtime", heartbeat_period_s=0.2, address=addr)
        elapsed = time.perf_counter() - t0
        tx.close()
        msgs = _receive(rx, 0.3)
    finally:
        rx.close()
    assert stats.flow_sent == 12 and stats.span_s == pytest.approx(12 * 0.044444, abs=1e-5)
    assert stats.span_s - 1e-3 <= elapsed < stats.span_s + 0.3  # not sent at once, not late by much
    assert np.all(stats.lateness_s >= 0) and np.median(stats.lateness_s) < 0.02
    assert stats.heartbeats >= 3  # 0.2 s period over 0.53 s
    assert sum(m.get_type() == "OPTICAL_FLOW_RAD" for m in msgs) == 12


# ---- (c) clear errors -----------------------------------------------------------------------------------------


@pytest.mark.parametrize("bad, says", [
    ("127.0.0.1:14550", "SCHEME:HOST:PORT"),
    ("udpout:127.0.0.1", "SCHEME:HOST:PORT"),
    ("serial:/dev/ttyUSB0:57600", "unknown scheme"),
    ("udpout:127.0.0.1:port", "port must be a number"),
    ("udpout:127.0.0.1:70000", "port must be a number"),
    ("udpout::14550", "needs a host"),
])
def test_malformed_address_is_a_config_error(bad, says):
    with pytest.raises(ConfigError, match=says) as err:
        parse_address(bad)
    assert "udpout:127.0.0.1:14550" in str(err.value)  # the message shows a working example


def test_refused_tcp_link_is_a_config_error():
    import socket

    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()  # nothing listens there now
    with pytest.raises(ConfigError, match="cannot open MAVLink link tcp:127.0.0.1"):
        open_link(f"tcp:127.0.0.1:{port}")


def test_cli_bad_address_and_missing_log_are_one_clear_line(tmp_path, capsys):
    assert main(["stream", "--estimator", "oracle", "--mavlink", "udpout:localhost"]) == 2
    err = capsys.readouterr().err
    assert "SCHEME:HOST:PORT" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert main(["stream", "--log", str(tmp_path / "no-such-flight"), "--estimator", "oracle",
                 "--mavlink", "udpout:127.0.0.1:14550"]) == 2
    err = capsys.readouterr().err
    assert "no-such-flight" in err and "EuRoC" in err and "Traceback" not in err
