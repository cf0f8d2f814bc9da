"""Hostile flight logs for ``odometry``, ``fly --log``, ``simulate`` and the log API (ids ``log-``, ``fly-``, ``sim-``).

One small EuRoC log is simulated once per session (a 2 s line at 320 x 256 px,
noise-free sonar so every reading is valid) and copied into each case's folder
(frames hard-linked: a damage writes a new file, never into a shared one), then
damaged.  "ok" cases run the ground-truth oracle (no network, a fraction of a
second) and check the JSON: the counts each sensor policy reports are derived
here from the damage and the documented rules (an IMU must reach within
``imu_max_gap_s`` = 0.1 s of every frame; a used frame needs a valid range
reading within ``max_hold_s`` = 0.5 s), and the trajectory must still be right.
"""

from __future__ import annotations

import atexit
import functools
import json
import math
import os
import shutil
import tempfile
from pathlib import Path
from typing import Callable

import numpy as np

from hostile.harness import Case, Outcome

DURATION_S = 2.0
IMU_TOL_S = 0.1  # LogPolicy.imu_max_gap_s
HOLD_S = 0.5  # AltimeterConfig.max_hold_s
EVERY = 4


# --- the session's log ------------------------------------------------------------------


@functools.lru_cache(maxsize=1)
def base_log() -> Path:
    """``ROOT`` holding ``mav0/`` of the session's flight, written once."""
    from prgflow.simulation import FlightConfig, simulate_flight, write_euroc
    from prgflow.simulation.camera import CameraModel
    from prgflow.simulation.sonar import SonarConfig
    from prgflow.simulation.texture import TextureConfig
    from prgflow.simulation.trajectories import TrajectoryConfig

    config = FlightConfig(
        camera=CameraModel(width=320, height=256), sonar=SonarConfig(noise=False),
        texture=TextureConfig(metres_per_pixel=0.003, photos="procedural:4", n_procedural=3),
        trajectory=TrajectoryConfig(hover_s=0.2),
    )
    root = tempfile.mkdtemp(prefix="prgflow-hostile-log-")
    atexit.register(shutil.rmtree, root, True)
    write_euroc(simulate_flight("line", seed=1, duration=DURATION_S, config=config), root)
    return Path(root)


def _link_or_copy(src: str, dst: str) -> None:
    if src.endswith(".png"):
        try:
            os.link(src, dst)
            return
        except OSError:
            pass
    shutil.copy2(src, dst)


def _copy_log(tmp: Path) -> Path:
    shutil.copytree(base_log(), tmp / "log", copy_function=_link_or_copy)
    return tmp / "log" / "mav0"


def _stamps(rel: str) -> np.ndarray:
    """Seconds of every data row of the session log's ``rel`` CSV, as the reader computes them."""
    rows = [ln for ln in (base_log() / "mav0" / rel).read_text().splitlines() if ln and not ln.startswith("#")]
    return np.array([int(ln.split(",")[0]) for ln in rows], dtype=np.int64) * 1e-9


def _write(path: Path, data: str | bytes) -> None:
    """Replace ``path`` by a new file (never writes through a hard link into the session's log)."""
    if path.exists():
        path.unlink()
    path.write_bytes(data if isinstance(data, bytes) else data.encode())


def _edit_rows(rel: str, edit: Callable[[list[str], list[str]], list[str]], end: str = "\n") -> Callable[[Path], None]:
    """Damage: ``edit(header_lines, data_lines) -> new data lines`` of ``mav0/rel``."""
    def damage(mav: Path) -> None:
        lines = (mav / rel).read_text().splitlines()
        head = [ln for ln in lines if ln.startswith("#")]
        _write(mav / rel, "\n".join(head + edit(head, [ln for ln in lines if not ln.startswith("#")])) + end)
    return damage


def _keep_until(rel: str, t_max: float) -> Callable[[Path], None]:
    return _edit_rows(rel, lambda _h, rows: [r for r in rows if int(r.split(",")[0]) * 1e-9 <= t_max])


def _frame(k: int) -> str:
    """File name of frame ``k`` (in the frame list's order)."""
    rows = [ln for ln in (base_log() / "mav0" / "cam0" / "data.csv").read_text().splitlines() if ln and not ln.startswith("#")]
    return rows[k].split(",")[1]


def _frame_bytes(k: int, change: Callable[[bytes], bytes]) -> Callable[[Path], None]:
    def damage(mav: Path) -> None:
        path = mav / "cam0" / "data" / _frame(k)
        _write(path, change(path.read_bytes()))
    return damage


def _flip_middle(data: bytes) -> bytes:
    """Header and end chunk intact, image data scrambled: only decoding finds it."""
    b = bytearray(data)
    for i in range(len(b) // 2, len(b) // 2 + 200):
        b[i] ^= 0x5A
    return bytes(b)


def _small_png(_data: bytes) -> bytes:
    import cv2

    return cv2.imencode(".png", np.full((128, 160), 90, np.uint8))[1].tobytes()


def _yaml(text: str) -> Callable[[Path], None]:
    return lambda mav: _write(mav / "cam0" / "sensor.yaml", text)


def _sensor_yaml_with(**fields) -> Callable[[Path], None]:
    import yaml

    def damage(mav: Path) -> None:
        doc = yaml.safe_load((mav / "cam0" / "sensor.yaml").read_text())
        doc.update(fields)
        _write(mav / "cam0" / "sensor.yaml", yaml.safe_dump(doc))
    return damage


def log_with(*damages: Callable[[Path], None]) -> Callable[[Path], None]:
    """Setup: the session log copied to ``tmp/log``, then damaged."""
    def setup(tmp: Path) -> None:
        mav = _copy_log(tmp)
        for damage in damages:
            damage(mav)
    return setup


def _files(**files: str | bytes) -> Callable[[Path], None]:
    def setup(tmp: Path) -> None:
        for name, data in files.items():
            path = tmp / name.replace("__", ".")
            path.parent.mkdir(parents=True, exist_ok=True)
            _write(path, data)
    return setup


# --- damages with their expected effect -------------------------------------------------

def _nan_gyro(rows: range):
    def edit(_h, data):
        out = list(data)
        for k in rows:
            parts = out[k].split(",")
            out[k] = ",".join([parts[0], "nan"] + parts[2:])
        return out
    return _edit_rows("imu0/data.csv", edit)


def _swap(k: int):
    def edit(_h, data):
        out = list(data)
        out[k], out[k + 1] = out[k + 1], out[k]
        return out
    return edit


def _insert(k: int, text: str):
    return lambda _h, data: data[:k] + [text] + data[k:]


def _cut_last_field(_h, data):
    return data[:-1] + [data[-1][: data[-1].rindex(".") + 1]]  # "...,9.80123" -> "...,9."


def _imu_gap(t0: float, t1: float):
    return _edit_rows("imu0/data.csv", lambda _h, rows: [r for r in rows if not t0 < int(r.split(",")[0]) * 1e-9 < t1])


def _range_nan(k0: int, k1: int):
    def edit(_h, data):
        return [r.split(",")[0] + ",nan" if k0 <= k < k1 else r for k, r in enumerate(data)]
    return _edit_rows("range0/data.csv", edit)


IMU_CUT_S = 0.52
MAG_CUT_S = 1.0
NAN_RANGE = (10, 35)  # 25 readings, 0.50-1.70 s: 1.3 s without a valid one


def frames_beyond_imu(t_end: float) -> int:
    return int(np.sum(_stamps("cam0/data.csv") > t_end + IMU_TOL_S))


def poses(frames: int) -> int:
    return math.ceil(frames / EVERY)


def unmeasured_frames() -> np.ndarray:
    """Mask of used frames more than ``HOLD_S`` from every valid range reading after the NaN run."""
    t_range = _stamps("range0/data.csv")
    valid = np.delete(t_range, np.arange(*NAN_RANGE))
    t_used = _stamps("cam0/data.csv")[::EVERY]
    return np.min(np.abs(t_used[:, None] - valid[None, :]), axis=1) > HOLD_S


def mag_cut_counts() -> dict:
    """Skip on a magnetometer ending at MAG_CUT_S: the IMU rows it leaves bare go, then the frames they leave."""
    imu_t, cam_t, mag_t = _stamps("imu0/data.csv"), _stamps("cam0/data.csv"), _stamps("mag0/data.csv")
    mag_end = mag_t[mag_t <= MAG_CUT_S][-1]
    in_flight = (imu_t >= cam_t[0] - IMU_TOL_S) & (imu_t <= cam_t[-1] + IMU_TOL_S)
    bare = in_flight & (imu_t > mag_end + IMU_TOL_S)
    imu_end = imu_t[~bare][-1]
    return {"mag": {"samples_dropped": int(bare.sum())}, "imu": {"frames_dropped": frames_beyond_imu(imu_end)}}


# --- checks -----------------------------------------------------------------------------


def _summary(tmp: Path, name: str = "o.json") -> dict:
    text = (tmp / name).read_text()
    assert "NaN" not in text and "Infinity" not in text, "the JSON must be strict"
    return json.loads(text)


def result(issues: dict | Callable[[], dict] | None = None, n_poses: int | Callable[[], int] | None = None,
           rmse_max: float = 0.05, failed: int = 0, extra: Callable[[Path, dict], None] | None = None):
    """Check the odometry JSON: the issue counts, the poses, the failed pairs and a right trajectory."""
    def check(tmp: Path, _out: Outcome) -> None:
        s = _summary(tmp)
        want = issues() if callable(issues) else (issues or {})
        assert s["sensor_issues"] == want, f"sensor_issues {s['sensor_issues']} != {want}"
        if n_poses is not None:
            want_poses = n_poses() if callable(n_poses) else n_poses
            assert s["poses"] == want_poses, f"{s['poses']} poses, expected {want_poses}"
        assert s["failed_pairs"] == failed, f"{s['failed_pairs']} failed pairs, expected {failed}"
        assert s["errors_posyaw"]["rmse_m"] < rmse_max, s["errors_posyaw"]
        if extra is not None:
            extra(tmp, s)
    return check


def _held_heights(tmp: Path, _s: dict) -> None:
    """``hold``: the poses without a reading keep the last measured height (tilt changes it by < 1 cm)."""
    from prgflow.trajectory.tum import read_tum

    z = read_tum(str(tmp / "odo" / "estimate.tum")).pos[:, 2]
    gap = np.flatnonzero(unmeasured_frames())
    assert len(gap) and np.all(np.abs(z[gap] - z[gap[0] - 1]) < 0.01), z[gap[0] - 1: gap[-1] + 2]


def fly_result(issues: Callable[[], dict]):
    def check(tmp: Path, _out: Outcome) -> None:
        row = _summary(tmp, "f.json")["rows"][0]
        assert row["sensor_issues"] == issues(), row["sensor_issues"]
        assert row["rmse_m"] < 0.05
    return check


def printed(pattern: str):
    def check(_tmp: Path, out: Outcome) -> None:
        import re

        assert re.search(pattern, out.stdout), out.stdout[-500:]
    return check


# --- API cases --------------------------------------------------------------------------


def _api_open(policy_kw: dict):
    def run(tmp: Path):
        from prgflow.logpolicy import LogPolicy
        from prgflow.simulation import open_log

        return open_log(str(tmp / "log"), policy=LogPolicy(**policy_kw))
    return run


def _api_open_imu_short_skip(tmp: Path) -> None:
    log = _api_open({"imu": "skip"})(tmp)
    assert log.issues == {"imu": {"frames_dropped": frames_beyond_imu(IMU_CUT_S)}}, log.issues
    assert len(log) == len(_stamps("cam0/data.csv")) - frames_beyond_imu(IMU_CUT_S)
    assert log.cam_t[-1] <= IMU_CUT_S + IMU_TOL_S
    np.testing.assert_array_equal(log.load_frame(len(log) - 1).shape, (256, 320))


def _memory_flight(nan_rows: int):
    """A short simulated flight in memory with ``nan_rows`` NaN gyro samples (API users build these too)."""
    from prgflow.simulation import FlightConfig, simulate_flight
    from prgflow.simulation.texture import TextureConfig

    log = simulate_flight("line", seed=2, duration=0.3, config=FlightConfig(texture=TextureConfig(
        metres_per_pixel=0.003, photos="procedural:4", n_procedural=3)))
    log.gyro = log.gyro.copy()
    log.gyro[10:10 + nan_rows, 2] = np.nan
    return log


def _api_policy_on_memory_log(imu: str):
    def run(_tmp: Path):
        from prgflow.logpolicy import LogPolicy, apply_policy

        log = apply_policy(_memory_flight(4), LogPolicy(imu=imu))
        assert log.issues == {"imu": {"samples_dropped": 4}} and np.isfinite(log.gyro).all()
        assert len(log.imu_t) == len(log.accel) == len(log.mag) == 61 - 4
        return log
    return run


def _api_run_odometry_refuses_nan(_tmp: Path):
    from prgflow.odometry import build_flow_estimator, run_odometry

    log = _memory_flight(3)
    return run_odometry(log, build_flow_estimator("oracle", log))


def _api_bad_policy(_tmp: Path):
    from prgflow.logpolicy import LogPolicy

    return LogPolicy(range="interpolate")


def _api_read_euroc_file(tmp: Path):
    from prgflow.simulation import read_euroc

    return read_euroc(str(tmp / "notes.txt"))


# --- the table --------------------------------------------------------------------------

ORACLE = ("--estimator", "oracle")
JSON = ("--json", "{tmp}/o.json")


def odo(*extra: str) -> tuple[str, ...]:
    return ("odometry", "{tmp}/log", *ORACLE, *extra)


def fly(*extra: str) -> tuple[str, ...]:
    return ("fly", "--log", "{tmp}/log", *ORACLE, "--no-plot", "--out", "{tmp}/fly", *extra)


IMU = "imu0/data.csv"
RANGE = "range0/data.csv"
CAM = "cam0/data.csv"
imu_short = _keep_until(IMU, IMU_CUT_S)
mag_short = _keep_until("mag0/data.csv", MAG_CUT_S)
nan_range = _range_nan(*NAN_RANGE)
n_frames = 181

CASES = [
    # intact log: the baseline every damaged case is compared with
    Case("log-intact", "odometry", odo(*JSON), log_with(), "ok", check=result({}, poses(n_frames), rmse_max=0.03)),
    # IMU (and magnetometer) coverage, cut files, NaN, garbage, order, gaps
    Case("log-imu-short", "odometry", odo(*JSON), log_with(imu_short), match=r"imu0/data.csv: the IMU covers 0.000-0.520 s but the camera 0.000-2.000 s"),
    Case("log-imu-short-skip", "odometry", odo("--on-bad-imu", "skip", *JSON), log_with(imu_short), "ok",
         check=result(lambda: {"imu": {"frames_dropped": frames_beyond_imu(IMU_CUT_S)}}, lambda: poses(n_frames - frames_beyond_imu(IMU_CUT_S)))),
    Case("log-imu-cut-in-last-field", "odometry", odo(), log_with(_edit_rows(IMU, _cut_last_field, end="")),
         match=r"imu0/data.csv:402: the file ends inside this line"),
    Case("log-imu-cut-in-last-field-skip", "odometry", odo("--on-bad-imu", "skip", *JSON), log_with(_edit_rows(IMU, _cut_last_field, end="")),
         "ok", check=result({"imu": {"samples_dropped": 1}}, poses(n_frames))),
    Case("log-imu-nan-rows", "odometry", odo(), log_with(_nan_gyro(range(100, 103))), match=r"imu0/data.csv: gyro has 3 NaN"),
    Case("log-imu-nan-rows-skip", "odometry", odo("--on-bad-imu", "skip", *JSON), log_with(_nan_gyro(range(100, 103))), "ok",
         check=result({"imu": {"samples_dropped": 3}}, poses(n_frames))),
    Case("log-imu-garbage-line", "odometry", odo(), log_with(_edit_rows(IMU, _insert(50, "garbage,line,here,1,2,3,4"))),
         match=r"imu0/data.csv:52: not a number"),
    Case("log-imu-garbage-line-skip", "odometry", odo("--on-bad-imu", "skip", *JSON),
         log_with(_edit_rows(IMU, _insert(50, "\x00\xff\xfe binary junk"))), "ok", check=result({"imu": {"samples_dropped": 1}}, poses(n_frames))),
    Case("log-imu-unsorted", "odometry", odo(), log_with(_edit_rows(IMU, _swap(200))), match=r"imu0/data.csv: timestamps are unsorted at sample 200"),
    Case("log-imu-unsorted-skip", "odometry", odo("--on-bad-imu", "skip", *JSON), log_with(_edit_rows(IMU, _swap(200))), "ok",
         check=result({"imu": {"samples_dropped": 1}}, poses(n_frames))),
    Case("log-imu-gap", "odometry", odo(), log_with(_imu_gap(0.8, 1.1)), match=r"imu0/data.csv: 1 gap\(s\) longer than 0.1 s .* the longest 0.30"),
    Case("log-imu-gap-skip", "odometry", odo("--on-bad-imu", "skip", *JSON), log_with(_imu_gap(0.8, 1.1)), "ok",
         check=result({"imu": {"gaps_bridged": 1}}, poses(n_frames))),
    Case("log-imu-empty", "odometry", odo(), log_with(_edit_rows(IMU, lambda _h, _d: [])), match=r"imu0/data.csv has no data rows"),
    Case("log-imu-missing", "odometry", odo(), log_with(lambda mav: (mav / IMU).unlink()), match=r"imu0/data.csv not found"),
    Case("log-mag-short", "odometry", odo(), log_with(mag_short), match=r"mag0/data.csv: the magnetometer covers 0.000-1.000 s"),
    Case("log-mag-short-skip", "odometry", odo("--on-bad-imu", "skip", *JSON), log_with(mag_short), "ok",
         check=result(mag_cut_counts, lambda: poses(n_frames - mag_cut_counts()["imu"]["frames_dropped"]))),
    # range: NaN runs, a short file, garbage
    Case("log-range-nan-run", "odometry", odo(), log_with(nan_range),
         match=r"range0/data.csv: \d+ of 46 used frames have no valid range reading within 0.5 s"),
    Case("log-range-nan-run-hold", "odometry", odo("--on-bad-range", "hold", "--out", "{tmp}/odo", *JSON), log_with(nan_range), "ok",
         check=result(lambda: {"range": {"frames_held": int(unmeasured_frames().sum())}}, poses(n_frames), extra=_held_heights)),
    Case("log-range-nan-run-skip", "odometry", odo("--on-bad-range", "skip", *JSON), log_with(nan_range), "ok",
         check=result(lambda: {"range": {"frames_unmeasured": int(unmeasured_frames().sum())}}, poses(n_frames))),
    Case("log-range-short", "odometry", odo(), log_with(_keep_until(RANGE, 1.0)), match=r"range0/data.csv: .*valid readings end at 1.000 s"),
    Case("log-range-garbage-line", "odometry", odo(), log_with(_edit_rows(RANGE, _insert(5, "12x,1.4"))), match=r"range0/data.csv:7: not a number"),
    Case("log-range-garbage-line-skip", "odometry", odo("--on-bad-range", "skip", *JSON), log_with(_edit_rows(RANGE, _insert(5, "12x,1.4"))),
         "ok", check=result({"range": {"samples_dropped": 1}}, poses(n_frames))),
    Case("log-range-all-nan", "odometry", odo("--on-bad-range", "hold"), log_with(_range_nan(0, 41)), match=r"range0/data.csv: no valid altimeter reading"),
    # camera frames: truncated, odd-sized, missing, corrupt inside
    Case("log-frame-truncated", "odometry", odo(), log_with(_frame_bytes(41, lambda b: b[: len(b) // 2])), match=r"frame .*\.png is truncated"),
    Case("log-frame-truncated-skip", "odometry", odo("--on-bad-frame", "skip", *JSON), log_with(_frame_bytes(41, lambda b: b[: len(b) // 2])),
         "ok", check=result({"frame": {"frames_skipped": 1}}, poses(n_frames - 1))),
    Case("log-frame-odd-size", "odometry", odo(), log_with(_frame_bytes(41, _small_png)), match=r"160x128 px, the camera's frames are 320x256"),
    Case("log-frame-odd-size-skip", "odometry", odo("--on-bad-frame", "skip", *JSON), log_with(_frame_bytes(41, _small_png)), "ok",
         check=result({"frame": {"frames_skipped": 1}}, poses(n_frames - 1))),
    Case("log-frame-missing", "odometry", odo(), log_with(lambda mav: (mav / "cam0" / "data" / _frame(7)).unlink()), match=r"frame .*\.png is missing"),
    Case("log-frame-corrupt-inside", "odometry", odo(), log_with(_frame_bytes(40, _flip_middle)), match=r"cannot read frame .*\.png.*on-bad-frame skip"),
    Case("log-frame-corrupt-inside-skip", "odometry", odo("--on-bad-frame", "skip", *JSON), log_with(_frame_bytes(40, _flip_middle)), "ok",
         check=result({"frame": {"frames_skipped": 1}}, poses(n_frames), failed=2, rmse_max=0.05)),  # frame 40 ends one pair, starts the next
    Case("log-frame-empty-file", "odometry", odo(), log_with(_frame_bytes(3, lambda _b: b"")), match=r"frame .*\.png is empty"),
    # the frame list and the camera's sensor.yaml
    Case("log-camcsv-garbage-line", "odometry", odo(), log_with(_edit_rows(CAM, _insert(20, "oops,frame.png"))), match=r"cam0/data.csv:22: not a timestamp"),
    Case("log-camcsv-garbage-line-skip", "odometry", odo("--on-bad-frame", "skip", *JSON), log_with(_edit_rows(CAM, _insert(20, "oops,frame.png"))),
         "ok", check=result({"frame": {"frames_skipped": 1}}, poses(n_frames))),
    Case("log-camcsv-empty", "odometry", odo(), log_with(lambda mav: _write(mav / CAM, "")), match=r"cam0/data.csv lists no frames"),
    Case("log-camcsv-unsorted", "odometry", odo(), log_with(_edit_rows(CAM, _swap(60))), match=r"cam0/data.csv: camera timestamps are unsorted at sample 60"),
    Case("log-camcsv-unsorted-skip", "odometry", odo("--on-bad-frame", "skip", *JSON), log_with(_edit_rows(CAM, _swap(60))), "ok",
         check=result({"frame": {"frames_skipped": 1}}, poses(n_frames - 1))),
    Case("log-sensor-yaml-short-intrinsics", "odometry", odo(), log_with(_sensor_yaml_with(intrinsics=[1000.0, 1000.0])),
         match=r"cam0/sensor.yaml: 'intrinsics' must hold 4 numbers"),
    Case("log-sensor-yaml-a-list", "odometry", odo(), log_with(_yaml("- 1\n- 2\n")), match=r"cam0/sensor.yaml must be a YAML mapping"),
    Case("log-sensor-yaml-broken", "odometry", odo(), log_with(_yaml("intrinsics: [1, 2\nresolution: ]")), match=r"cam0/sensor.yaml is not valid YAML"),
    Case("log-sensor-yaml-bad-T_BS", "odometry", odo(), log_with(_sensor_yaml_with(T_BS={"data": ["a", "b"]})), match=r"cam0/sensor.yaml: 'T_BS' must hold 16"),
    Case("log-sensor-yaml-bad-resolution", "odometry", odo(), log_with(_sensor_yaml_with(resolution=[320.5, -2])), match=r"'resolution' must be two positive"),
    # not a log at all
    Case("log-bag-random-bytes", "odometry", ("odometry", "{tmp}/x.bag", "--diag-fov", "22"), _files(x__bag=os.urandom(4096)),
         match=r"x.bag is not a readable ROS 1 bag"),
    Case("log-bag-text-file", "odometry", ("odometry", "{tmp}/notes.bag"), _files(notes__bag="these are my flight notes\n"),
         match=r"notes.bag is not a readable ROS 1 bag"),
    Case("log-missing-folder", "odometry", ("odometry", "{tmp}/no-such-log"), match=r"no-such-log not found"),
    Case("log-not-euroc-folder", "odometry", ("odometry", "{tmp}/stuff"), _files(**{"stuff/readme.txt": "hi"}), match=r"stuff is neither a EuRoC/ASL folder"),
    Case("log-text-file-as-log", "odometry", ("odometry", "{tmp}/notes.txt"), _files(notes__txt="hi"), match=r"notes.txt is neither"),
    # output paths and options checked before the run
    Case("log-json-is-a-folder", "odometry", odo("--json", "{tmp}/log"), log_with(), match=r"--json .*log: is a folder"),
    Case("log-json-under-a-file", "odometry", odo("--json", "{tmp}/notes.txt/o.json"), _files(notes__txt="keep me"), match=r"--json .*notes.txt is a file"),
    Case("log-out-is-a-file", "odometry", odo("--out", "{tmp}/notes.txt"), _files(notes__txt="keep me"), match=r"--out .*notes.txt: is a file"),
    Case("log-every-zero", "odometry", odo("--every", "0"), log_with(), match=r"every \(--every\) must be >= 1"),
    Case("log-fusion-config-binary", "odometry", odo("--fusion", "eskf", "--fusion-config", "{tmp}/f.json"), _files(f__json=b"\xff\xfe\x00junk"),
         match=r"--fusion-config .*f.json: cannot read it as JSON"),
    Case("log-bad-policy-value", "odometry", odo("--on-bad-imu", "hold"), log_with(), match=r"invalid choice: 'hold'"),
    # the Python API
    Case("log-api-open-log-skip", "api", _api_open_imu_short_skip, log_with(imu_short), "ok"),
    Case("log-api-open-log-refuse", "api", _api_open({}), log_with(nan_range, imu_short), match=r"imu0/data.csv: the IMU covers 0.000-0.520 s"),
    Case("log-api-apply-policy-skip", "api", _api_policy_on_memory_log("skip"), expect="ok"),
    Case("log-api-apply-policy-refuse", "api", _api_policy_on_memory_log("refuse"), match=r"sim-line-seed2 \(imu\): gyro has 4 NaN/inf samples"),
    Case("log-api-run-odometry-nan-imu", "api", _api_run_odometry_refuses_nan, match=r"gyro has 3 NaN/inf samples .*--on-bad-imu skip"),
    Case("log-api-bad-policy", "api", _api_bad_policy, match=r"range=.*must be one of refuse, hold, skip, got 'interpolate'"),
    Case("log-api-read-euroc-file", "api", _api_read_euroc_file, _files(notes__txt="hi"), match=r"notes.txt is a file, not a EuRoC/ASL folder"),
    # fly --log
    Case("fly-log-imu-short", "fly", fly(), log_with(imu_short), match=r"imu0/data.csv: the IMU covers 0.000-0.520 s"),
    Case("fly-log-imu-short-skip", "fly", fly("--on-bad-imu", "skip", "--json", "{tmp}/f.json"), log_with(imu_short), "ok",
         check=fly_result(lambda: {"imu": {"frames_dropped": frames_beyond_imu(IMU_CUT_S)}})),
    Case("fly-log-range-hold", "fly", fly("--on-bad-range", "hold", "--json", "{tmp}/f.json"), log_with(nan_range), "ok",
         check=fly_result(lambda: {"range": {"frames_held": int(unmeasured_frames().sum())}})),
    Case("fly-log-frame-truncated", "fly", fly(), log_with(_frame_bytes(41, lambda b: b[:100])), match=r"frame .*\.png is truncated"),
    Case("fly-log-missing", "fly", ("fly", "--log", "{tmp}/nope", *ORACLE), match=r"nope not found"),
    Case("fly-json-is-a-folder", "fly", ("fly", "--json", "{tmp}"), match=r"--json .*: is a folder"),
    Case("fly-out-is-a-file", "fly", ("fly", "--out", "{tmp}/notes.txt"), _files(notes__txt="keep me"), match=r"--out .*notes.txt: is a file"),
    Case("fly-duration-too-long", "fly", ("fly", "--all", "--duration", "15"), match=r"--duration must lie in \(0, 9.\d\d\] s for trajectory 'line'"),
    Case("fly-refine-passes-negative", "fly", ("fly", "--refine-passes", "-1"), match=r"--refine-passes must be >= 0"),
    # simulate
    Case("sim-used-folder", "simulate", ("simulate", "--out", "{tmp}/log", "--duration", "0.05"), log_with(),
         match=r"log/mav0 already holds a flight; .*--overwrite"),
    Case("sim-out-is-a-file", "simulate", ("simulate", "--out", "{tmp}/notes.txt"), _files(notes__txt="keep me"), match=r"--out .*notes.txt: is a file"),
    Case("sim-out-under-a-file", "simulate", ("simulate", "--out", "{tmp}/notes.txt/sim"), _files(notes__txt="keep me"), match=r"--out .*is a file"),
    Case("sim-duration-negative", "simulate", ("simulate", "--out", "{tmp}/s", "--duration", "-1"), match=r"duration must lie in"),
    Case("sim-duration-nan", "simulate", ("simulate", "--out", "{tmp}/s", "--duration", "nan"), match=r"duration must lie in"),
    Case("sim-seed-negative", "simulate", ("simulate", "--out", "{tmp}/s", "--seed", "-4"), match=r"--seed: must be an integer >= 0"),
    Case("fly-seed-negative", "fly", ("fly", "--seed", "-1"), match=r"--seed: must be an integer >= 0"),
    Case("fly-threads-negative", "fly", ("fly", "--threads", "-1"), match=r"--threads: must be an integer >= 1"),
    # stream takes the same damaged-log policies its errors recommend
    Case("stream-log-imu-short", "stream", ("stream", "--mavlink", "udpout:127.0.0.1:9", "--log", "{tmp}/log", *ORACLE, "--rate", "max"),
         log_with(imu_short), match=r"the IMU covers 0.000-0.520 s.*--on-bad-imu skip"),
    Case("stream-log-imu-short-skip", "stream", ("stream", "--mavlink", "udpout:127.0.0.1:9", "--log", "{tmp}/log", *ORACLE, "--rate", "max",
                                                 "--on-bad-imu", "skip"), log_with(imu_short), "ok"),
    Case("stream-seed-negative", "stream", ("stream", "--mavlink", "udpout:127.0.0.1:9", "--seed", "-1"), match=r"--seed: must be an integer >= 0"),
    # --fusion-config names a JSON file; its fields are checked one by one
    Case("log-fusion-config-inline-json", "odometry", odo("--fusion", "eskf", "--fusion-config", '{"altimeter_sigma": 0.05}'), log_with(),
         match=r"--fusion-config .*: no such file; give the path of a JSON file"),
    Case("log-fusion-config-fraction-int", "odometry", odo("--fusion", "eskf", "--fusion-config", "{tmp}/f.json"),
         _files(f__json='{"max_rejects": 2.5}'), match=r"bad value in the fusion config: max_rejects 2.5 is not a whole number"),
    Case("log-fusion-config-scalar-for-list", "odometry", odo("--fusion", "eskf", "--fusion-config", "{tmp}/f.json"),
         _files(f__json='{"vis_vel_sigma": 5}'), match=r"bad value in the fusion config: vis_vel_sigma 5 is not a list of numbers"),
    Case("log-fusion-config-word", "odometry", odo("--fusion", "eskf", "--fusion-config", "{tmp}/f.json"),
         _files(f__json='{"altimeter_sigma": "low"}'), match=r"bad value in the fusion config: altimeter_sigma 'low' is not a number"),
]
