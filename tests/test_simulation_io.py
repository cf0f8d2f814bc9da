"""Flight logs on disk: EuRoC write -> read round trips, ROS 1/2 bags written with rosbags' writers, the CLI."""

from __future__ import annotations

import dataclasses
import os

import cv2
import numpy as np
import pytest
import yaml

from prgflow.cli.main import main
from prgflow.errors import DataError, InputError
from prgflow.logpolicy import LogPolicy
from prgflow.simulation import BagTopics, FlightConfig, open_log, read_euroc, read_rosbag, simulate_flight, write_euroc
from prgflow.simulation.texture import TextureConfig

FAST = FlightConfig(texture=TextureConfig(metres_per_pixel=0.003, photos="procedural:4", n_procedural=3))


@pytest.fixture(scope="module")
def short_flight():
    return simulate_flight("square", seed=5, duration=0.3, camera_noise=True, config=FAST)


def assert_same_log(a, b, frames: bool = True, range_rtol: float = 1e-9):
    for name in ("cam_t", "imu_t", "gyro", "accel", "mag", "range_t", "gt_t", "gt_pos", "gt_quat", "K", "B_T_C"):
        np.testing.assert_allclose(getattr(b, name), getattr(a, name), rtol=1e-9, atol=1e-9, err_msg=name)
    np.testing.assert_array_equal(np.isnan(b.range_m), np.isnan(a.range_m))
    np.testing.assert_allclose(b.range_m, a.range_m, rtol=range_rtol)
    assert tuple(b.image_size) == tuple(a.image_size)
    if frames:
        for i in range(len(a)):
            np.testing.assert_array_equal(b.load_frame(i), a.load_frame(i))


def test_euroc_write_read_round_trip(tmp_path, short_flight):
    mav = write_euroc(short_flight, str(tmp_path))
    assert sorted(os.listdir(mav)) == ["body.yaml", "cam0", "imu0", "mag0", "prgflow.yaml", "range0", "state_groundtruth_estimate0"]
    back = read_euroc(str(tmp_path))
    assert_same_log(short_flight, back)
    for key in ("gt_vel", "gt_gyro_bias", "gt_accel_bias"):
        np.testing.assert_allclose(back.meta[key], short_flight.meta[key], atol=1e-9)
    assert back.name == short_flight.name and back.meta["trajectory"] == "square"
    cam = yaml.safe_load(open(os.path.join(mav, "cam0", "sensor.yaml")))
    assert cam["rate_hz"] == 90.0 and cam["resolution"] == [640, 480]
    assert read_euroc(mav).name == back.name  # the mav0 folder itself also works


def _fake_real_euroc(root, distortion):
    """A tiny folder in the layout of a real EuRoC MAV sequence (752x480, distortion, vicon0, 1e18 ns stamps)."""
    mav = os.path.join(root, "MH_00", "mav0")
    os.makedirs(os.path.join(mav, "cam0", "data"))
    rng = np.random.default_rng(0)
    t0 = 1403636579763555584
    img = cv2.GaussianBlur(rng.integers(0, 255, (480, 752), dtype=np.uint8), (0, 0), 2)
    with open(os.path.join(mav, "cam0", "data.csv"), "w") as f:
        f.write("#timestamp [ns],filename\n")
        for k in range(3):
            cv2.imwrite(os.path.join(mav, "cam0", "data", f"{t0 + k * 50_000_000}.png"), img)
            f.write(f"{t0 + k * 50_000_000},{t0 + k * 50_000_000}.png\n")
    T_BS = [0.0148655429818, -0.999880929698, 0.00414029679422, -0.0216401454975, 0.999557249008, 0.0149672133247,
            0.025715529948, -0.064676986768, -0.0257744366974, 0.00375618835797, 0.999660727178, 0.00981073058949,
            0.0, 0.0, 0.0, 1.0]
    with open(os.path.join(mav, "cam0", "sensor.yaml"), "w") as f:
        f.write("%YAML:1.0\n# General sensor definitions.\nsensor_type: camera\ncomment: VI-Sensor cam0 (MT9M034)\n"
                f"T_BS:\n  cols: 4\n  rows: 4\n  data: {T_BS}\nrate_hz: 20\nresolution: [752, 480]\n"
                "camera_model: pinhole\nintrinsics: [458.654, 457.296, 367.215, 248.375]\n"
                f"distortion_model: radial-tangential\ndistortion_coefficients: {distortion}\n")
    os.makedirs(os.path.join(mav, "imu0"))
    with open(os.path.join(mav, "imu0", "data.csv"), "w") as f:
        f.write("#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]\n")
        for k in range(30):
            f.write(f"{t0 + k * 5_000_000},-0.099134701513277898,0.14032447186034408,0.02094395102393195,8.1476917083333333,-0.37592158333333331,-2.4026292499999999\n")
    os.makedirs(os.path.join(mav, "vicon0"))
    with open(os.path.join(mav, "vicon0", "data.csv"), "w") as f:
        f.write("#timestamp [ns], p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], q_RS_z []\n")
        for k in range(10):
            f.write(f"{t0 + k * 10_000_000},0.8,{k * 0.01},1.2,1,0,0,0\n")
    return os.path.dirname(mav), img


def test_reads_a_real_euroc_layout_and_undistorts(tmp_path):
    dist = [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]
    seq, img = _fake_real_euroc(str(tmp_path), dist)
    log = open_log(seq)
    assert log.image_size == (752, 480) and len(log) == 3 and len(log.imu_t) == 30
    assert log.cam_t[1] - log.cam_t[0] == pytest.approx(0.05, abs=1e-6)
    assert log.meta["gt_source"] == "vicon0" and log.mag is None and len(log.range_t) == 0
    np.testing.assert_allclose(log.B_T_C[0, :2], [0.0148655429818, -0.999880929698])
    np.testing.assert_allclose(log.accel[0], [8.1476917083333333, -0.37592158333333331, -2.4026292499999999])
    expected = cv2.undistort(img, log.K, np.array(dist))
    diff = np.abs(log.load_frame(0).astype(int) - expected)[20:-20, 20:-20]  # away from the border
    assert np.median(diff) <= 1


def test_euroc_errors_are_clear(tmp_path, short_flight):
    with pytest.raises(DataError, match="not a EuRoC/ASL folder"):
        read_euroc(str(tmp_path))
    mav = write_euroc(short_flight, str(tmp_path / "a"))
    imu_csv = os.path.join(mav, "imu0", "data.csv")
    lines = open(imu_csv).read().splitlines()
    bad = lines[:5] + [lines[5].split(",")[0] + ",nan" + ",0" * 5] + lines[6:]
    open(imu_csv, "w").write("\n".join(bad) + "\n")
    with pytest.raises(InputError, match="gyro has 1 NaN"):
        read_euroc(mav)
    open(imu_csv, "w").write("\n".join(lines[:5] + [lines[4]] + lines[5:]) + "\n")
    with pytest.raises(InputError, match="imu0/data.csv: timestamps are duplicated at sample 3"):
        read_euroc(mav)
    os.remove(imu_csv)
    with pytest.raises(DataError, match="imu0/data.csv not found"):
        read_euroc(mav)


# ---------------------------------------------------------------- ROS bags
def _header(ts, t: float, ros1: bool):
    stamp = ts.types["builtin_interfaces/msg/Time"](sec=int(t), nanosec=int(round((t - int(t)) * 1e9)))
    fields = dict(stamp=stamp, frame_id="base")
    if ros1:
        fields["seq"] = 0
    return ts.types["std_msgs/msg/Header"](**fields)


def _messages(ts, log, ros1: bool, compressed: bool, imu_t=None):
    """``[(topic, msgtype, t, msg)]`` of ``log`` as sensor_msgs messages."""
    T = ts.types
    vec = T["geometry_msgs/msg/Vector3"]
    out = []
    for i, t in enumerate(log.cam_t):
        frame = log.load_frame(i)
        if compressed:
            msg = T["sensor_msgs/msg/CompressedImage"](header=_header(ts, t, ros1), format="png",
                                                      data=np.frombuffer(cv2.imencode(".png", frame)[1].tobytes(), np.uint8))
            out.append(("/cam/compressed", msg.__msgtype__, t, msg))
        else:
            h, w = frame.shape
            msg = T["sensor_msgs/msg/Image"](header=_header(ts, t, ros1), height=h, width=w, encoding="mono8",
                                            is_bigendian=0, step=w, data=frame.ravel())
            out.append(("/cam", msg.__msgtype__, t, msg))
    K = log.K
    info_fields = dict(header=_header(ts, log.cam_t[0], ros1), height=480, width=640, distortion_model="plumb_bob",
                       binning_x=0, binning_y=0,
                       roi=T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False))
    names = ("D", "K", "R", "P") if ros1 else ("d", "k", "r", "p")
    info_fields.update(zip(names, (np.zeros(5), K.ravel(), np.eye(3).ravel(), np.c_[K, np.zeros(3)].ravel())))
    info = T["sensor_msgs/msg/CameraInfo"](**info_fields)
    out.append(("/cam/info", info.__msgtype__, log.cam_t[0], info))
    for k, t in enumerate(log.imu_t if imu_t is None else imu_t):
        imu = T["sensor_msgs/msg/Imu"](
            header=_header(ts, t, ros1), orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
            orientation_covariance=np.zeros(9), angular_velocity=vec(*log.gyro[k]), angular_velocity_covariance=np.zeros(9),
            linear_acceleration=vec(*log.accel[k]), linear_acceleration_covariance=np.zeros(9))
        out.append(("/imu", imu.__msgtype__, t, imu))
        mag = T["sensor_msgs/msg/MagneticField"](header=_header(ts, t, ros1), magnetic_field=vec(*log.mag[k] * 1e-6),
                                                 magnetic_field_covariance=np.zeros(9))
        out.append(("/mag", mag.__msgtype__, t, mag))
    for t, r in zip(log.range_t, log.range_m):
        rng = T["sensor_msgs/msg/Range"](header=_header(ts, t, ros1), radiation_type=0, field_of_view=0.5,
                                         min_range=0.2, max_range=5.0, range=float(r) if np.isfinite(r) else float("inf"))
        out.append(("/sonar", rng.__msgtype__, t, rng))
    return sorted(out, key=lambda m: m[2])


def write_bag(path, log, ros1: bool, compressed: bool = False, imu_t=None):
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    if ros1:
        from rosbags.rosbag1 import Writer

        writer, serialize = Writer(path), ts.serialize_ros1
    else:
        from rosbags.rosbag2 import Writer

        writer, serialize = Writer(path, version=9), ts.serialize_cdr
    conns = {}
    with writer:
        for topic, msgtype, t, msg in _messages(ts, log, ros1, compressed, imu_t):
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msgtype, typestore=ts)
            writer.write(conns[topic], int(round(t * 1e9)) + 1, serialize(msg, msgtype))


@pytest.mark.parametrize("ros1,compressed", [(False, False), (True, True)])
def test_rosbag_round_trip(tmp_path, short_flight, ros1, compressed):
    path = str(tmp_path / ("flight.bag" if ros1 else "flight"))
    write_bag(path, short_flight, ros1=ros1, compressed=compressed)
    image_topic = "/cam/compressed" if compressed else "/cam"
    topics = BagTopics(image=image_topic, imu="/imu", range="/sonar", mag="/mag", camera_info="/cam/info")
    back = open_log(path, topics)
    expected = short_flight
    np.testing.assert_allclose(back.mag * 1e6, expected.mag, atol=1e-6)  # tesla in the bag
    back.mag = expected.mag
    back.gt_t, back.gt_pos, back.gt_quat = expected.gt_t, expected.gt_pos, expected.gt_quat  # bags carry no truth
    assert_same_log(expected, back, range_rtol=1e-6)  # sensor_msgs/Range is float32
    assert back.meta["source"] == "rosbag"


def test_rosbag_errors_are_clear(tmp_path, short_flight):
    path = str(tmp_path / "ok")
    write_bag(path, short_flight, ros1=False)
    with pytest.raises(DataError, match=r"imu topic '/imu0' not found; the bag has: /cam \[sensor_msgs/msg/Image\], /cam/info"):
        read_rosbag(path, "/cam", "/imu0", camera_info_topic="/cam/info")
    with pytest.raises(DataError, match="is sensor_msgs/msg/Imu, expected sensor_msgs/msg/Image"):
        read_rosbag(path, "/imu", "/imu", camera_info_topic="/cam/info")
    with pytest.raises(InputError, match="intrinsics unknown"):
        read_rosbag(path, "/cam", "/imu")
    fov = read_rosbag(path, "/cam", "/imu", diag_fov_deg=22.0)
    np.testing.assert_allclose(fov.K, short_flight.K)
    # a duplicated IMU stamp
    dup = short_flight.imu_t.copy()
    dup[7] = dup[6]
    write_bag(str(tmp_path / "dup"), short_flight, ros1=False, imu_t=dup)
    with pytest.raises(InputError, match="topic '/imu': timestamps are duplicated at sample 6"):
        read_rosbag(str(tmp_path / "dup"), "/cam", "/imu", diag_fov_deg=22.0)
    # a NaN gyro sample
    nan_log = simulate_flight("square", seed=5, duration=0.3, config=FAST)
    nan_log.gyro = nan_log.gyro.copy()
    nan_log.gyro[3, 1] = np.nan
    write_bag(str(tmp_path / "nan.bag"), nan_log, ros1=True)
    with pytest.raises(InputError, match="gyro has 1 NaN"):
        open_log(str(tmp_path / "nan.bag"), BagTopics(image="/cam", imu="/imu", diag_fov_deg=22.0))


def test_rosbag_bad_frames_follow_the_frame_policy(tmp_path, short_flight):
    orig = short_flight.load_frame
    odd = dataclasses.replace(short_flight, load_frame=lambda i: orig(i)[:240, :320] if i == 3 else orig(i))
    path = str(tmp_path / "odd")
    write_bag(path, odd, ros1=False)
    with pytest.raises(DataError, match=r"image 3 is 320x240 px, the first was 640x480.*--on-bad-frame skip"):
        read_rosbag(path, "/cam", "/imu", diag_fov_deg=22.0)
    log = read_rosbag(path, "/cam", "/imu", diag_fov_deg=22.0, policy=LogPolicy(frame="skip"))
    assert log.issues == {"frame": {"frames_skipped": 1}} and len(log) == len(short_flight) - 1
    np.testing.assert_array_equal(log.load_frame(3), orig(4))


def test_not_a_bag_is_said_before_anything_else(tmp_path):
    (tmp_path / "noise.bag").write_bytes(np.random.default_rng(0).bytes(2048))
    (tmp_path / "notes.bag").write_text("flight notes\n")
    for name in ("noise.bag", "notes.bag"):  # not "camera intrinsics unknown": the file is no bag at all
        with pytest.raises(DataError, match=f"{name} is not a readable ROS 1 bag or ROS 2 bag folder"):
            open_log(str(tmp_path / name))


def test_open_log_rejects_unknown_paths(tmp_path):
    with pytest.raises(DataError, match="not found"):
        open_log(str(tmp_path / "nothing"))
    (tmp_path / "x.txt").write_text("hello")
    with pytest.raises(DataError, match="neither a EuRoC/ASL folder"):
        open_log(str(tmp_path / "x.txt"))


def test_cli_simulate_writes_the_simulated_flight(tmp_path, capsys):
    out = str(tmp_path / "sim")
    assert main(["simulate", "--trajectory", "line", "--seed", "3", "--duration", "0.1", "--out", out]) == 0
    assert "sim-line-seed3" in capsys.readouterr().out
    back = read_euroc(out)
    assert_same_log(simulate_flight("line", seed=3, duration=0.1), back)
    before = open(os.path.join(out, "mav0", "imu0", "data.csv")).read()
    assert main(["simulate", "--trajectory", "line", "--seed", "4", "--duration", "0.1", "--out", out]) == 2
    assert "already holds a flight" in capsys.readouterr().err  # never clobbered without --overwrite
    assert open(os.path.join(out, "mav0", "imu0", "data.csv")).read() == before
    assert main(["simulate", "--trajectory", "line", "--seed", "4", "--duration", "0.1", "--out", out, "--overwrite"]) == 0
    assert_same_log(simulate_flight("line", seed=4, duration=0.1), read_euroc(out))
    assert os.listdir(out) == ["mav0"]  # no partial or old copy left beside it
    fresh = str(tmp_path / "fresh")
    assert main(["simulate", "--trajectory", "line", "--duration", "99", "--out", fresh]) == 2
    assert "duration must lie in" in capsys.readouterr().err
    assert not os.path.exists(fresh)


def test_simulate_records_the_length_flown(tmp_path, capsys):
    from prgflow.simulation import make_trajectory

    full = simulate_flight("circle", duration=None, config=FAST)
    assert full.meta["length_m"] == pytest.approx(12.21, abs=0.01)
    cut = simulate_flight("circle", duration=5.0, config=FAST)
    # the first second is a hover, then the loop starts from rest: a polyline through the truth at 100 Hz
    steps = np.linalg.norm(np.diff(cut.gt_pos, axis=0), axis=1).sum()
    assert cut.meta["length_m"] == pytest.approx(steps, rel=1e-3) and 0.1 < cut.meta["length_m"] < 0.5
    assert cut.meta["full_length_m"] == pytest.approx(make_trajectory("circle").length_m)
    out = str(tmp_path / "sim")
    short = simulate_flight("line", duration=1.6)  # 0.6 s after the hover: a few centimetres
    assert main(["simulate", "--trajectory", "line", "--duration", "1.6", "--out", out]) == 0
    assert f"path {short.meta['length_m']:.2f} m flown" in capsys.readouterr().out
    recorded = yaml.safe_load(open(os.path.join(out, "mav0", "prgflow.yaml")))["length_m"]
    assert recorded == pytest.approx(short.meta["length_m"]) and recorded < 0.2


def test_cli_odometry_reads_the_folder_and_writes_tum(tmp_path, capsys):
    from prgflow.trajectory.tum import read_tum

    out = str(tmp_path / "sim")
    assert main(["simulate", "--trajectory", "line", "--duration", "2.5", "--out", out]) == 0
    js = str(tmp_path / "odo.json")
    assert main(["odometry", out, "--estimator", "oracle", "--out", str(tmp_path / "odo"), "--json", js]) == 0
    est = read_tum(str(tmp_path / "odo" / "estimate.tum"))
    gt = read_tum(str(tmp_path / "odo" / "groundtruth.tum"))
    assert len(est.t) == 226 // 4 + 1 and len(gt.t) == 251  # a pose every fourth frame; truth at 100 Hz
    import json

    summary = json.load(open(js))
    assert summary["errors_posyaw"]["length_m"] > 0.05 and summary["errors_posyaw"]["rmse_m"] < 0.02
    assert main(["odometry", str(tmp_path / "missing")]) == 2
    assert "not found" in capsys.readouterr().err
