"""EuRoC / ASL folder layout: ``write_euroc`` for simulated flights, ``read_euroc``
for those and for real EuRoC MAV sequences.

Layout (``ROOT/mav0/...``; ``read_euroc`` accepts ``ROOT`` or ``ROOT/mav0``)::

    cam0/data.csv, cam0/data/<ns>.png, cam0/sensor.yaml   (EuRoC)
    imu0/data.csv, imu0/sensor.yaml                       (EuRoC)
    state_groundtruth_estimate0/data.csv                  (EuRoC; or vicon0/ mocap0/)
    range0/data.csv   ``#timestamp [ns],range [m]``      (this package; NaN = dropout)
    mag0/data.csv     ``#timestamp [ns],m_x [uT],...``   (this package)
    body.yaml, prgflow.yaml (name, intrinsics, sensor rates, simulation facts)

Convention:
    timestamps are integer nanoseconds on disk, float seconds in the FlightLog
    (``t = ns * 1e-9``).  ``T_BS`` in a ``sensor.yaml`` is ``B_T_S`` (sensor ->
    body, row-major).  The FlightLog body frame is the IMU frame
    (``B_T_C = inv(B_T_imu) @ B_T_cam``; EuRoC's ``imu0`` has ``T_BS = I``).
    Ground-truth quaternions are ``W_q_B`` (w, x, y, z).  Frames with
    radial-tangential distortion are undistorted on load, keeping ``K``.
"""

from __future__ import annotations

import logging
import os
import shutil
import tempfile
from typing import Callable

import cv2
import numpy as np
import yaml

from prgflow.errors import DataError, InputError
from prgflow.flightlog import FlightLog
from prgflow.io_utils import atomic_path, write_text_atomic
from prgflow.logpolicy import LogPolicy, count_issue, hint, mag_at_imu
from prgflow.simulation.logcheck import validate_log
from prgflow.simulation.logfiles import (
    CsvRows, frame_problem, frame_size, load_yaml, read_csv_rows, read_frame_list, yaml_numbers, yaml_T_BS,
)

log = logging.getLogger(__name__)

GT_FOLDERS = ("state_groundtruth_estimate0", "vicon0", "mocap0")
IMU_HEADER = (
    "#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],"
    "a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]"
)
GT_HEADER = (
    "#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], q_RS_z [], "
    "v_RS_R_x [m s^-1], v_RS_R_y [m s^-1], v_RS_R_z [m s^-1], b_w_RS_S_x [rad s^-1], b_w_RS_S_y [rad s^-1], "
    "b_w_RS_S_z [rad s^-1], b_a_RS_S_x [m s^-2], b_a_RS_S_y [m s^-2], b_a_RS_S_z [m s^-2]"
)


def to_ns(t: np.ndarray) -> np.ndarray:
    return np.round(np.asarray(t, dtype=np.float64) * 1e9).astype(np.int64)


def _csv_text(header: str, ns: np.ndarray, values: np.ndarray) -> str:
    lines = [header]
    for stamp, row in zip(ns, np.asarray(values, dtype=np.float64).reshape(len(ns), -1)):
        lines.append(",".join([str(int(stamp))] + [f"{v:.12g}" for v in row]))
    return "\n".join(lines) + "\n"


def _sensor_yaml(sensor_type: str, comment: str, B_T_S: np.ndarray, **fields) -> str:
    doc = {"sensor_type": sensor_type, "comment": comment, "T_BS": {"cols": 4, "rows": 4, "data": [float(v) for v in B_T_S.ravel()]}}
    doc.update(fields)
    return yaml.safe_dump(doc, sort_keys=False, default_flow_style=None)


def write_euroc(log_: FlightLog, path: str, progress: Callable[[int, int], None] | None = None, overwrite: bool = False) -> str:
    """Write ``log_`` as a EuRoC/ASL folder ``path/mav0``; returns that folder.

    ``progress(done, total)`` is called after every frame (the CLI shows a bar).
    The flight is written under a temporary name inside ``path`` and renamed
    to ``mav0`` when complete, so an interrupted write leaves no half flight.
    An existing ``path/mav0`` is refused (InputError) unless ``overwrite``; it
    is then replaced only once the new one is complete.  Nothing else in
    ``path`` is touched.
    """
    mav = os.path.join(path, "mav0")
    if os.path.lexists(mav) and not overwrite:
        raise InputError(f"{mav} already exists (a flight written before?); write to another folder, "
                         "or replace it with overwrite=True (prgflow simulate --overwrite)")
    if os.path.exists(path) and not os.path.isdir(path):
        raise InputError(f"{path} is a file, not a folder; give a folder to write the flight into")
    os.makedirs(path, exist_ok=True)
    partial = tempfile.mkdtemp(prefix=".mav0-partial-", dir=path)
    try:
        _write_mav(log_, partial, progress)
        os.chmod(partial, 0o777 & ~_umask())  # mkdtemp makes it 0700
        _replace(partial, mav)
    finally:
        if os.path.exists(partial):
            shutil.rmtree(partial, ignore_errors=True)
    return mav


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _replace(new: str, target: str) -> None:
    """Rename folder ``new`` to ``target``; an existing ``target`` is moved aside first and removed after."""
    if not os.path.lexists(target):
        os.rename(new, target)
        return
    old = tempfile.mkdtemp(prefix=".mav0-old-", dir=os.path.dirname(target))
    aside = os.path.join(old, "mav0")
    os.rename(target, aside)
    os.rename(new, target)
    shutil.rmtree(old, ignore_errors=True)


def _write_mav(log_: FlightLog, mav: str, progress: Callable[[int, int], None] | None) -> None:
    """Every file of the EuRoC folder ``mav`` (the ``mav0`` level)."""
    os.makedirs(os.path.join(mav, "cam0", "data"), exist_ok=True)
    cam_ns = to_ns(log_.cam_t)
    names = []
    for i, stamp in enumerate(cam_ns):
        name = f"{stamp}.png"
        with atomic_path(os.path.join(mav, "cam0", "data", name)) as tmp:
            if not cv2.imwrite(tmp, log_.load_frame(i)):
                raise DataError(f"cannot write frame {i} to {mav}: is the disk full or read-only?")
        names.append(name)
        if progress is not None:
            progress(i + 1, len(cam_ns))
    write_text_atomic(
        os.path.join(mav, "cam0", "data.csv"),
        "#timestamp [ns],filename\n" + "".join(f"{s},{n}\n" for s, n in zip(cam_ns, names)),
    )
    K = np.asarray(log_.K, dtype=np.float64)
    rates = log_.meta.get("rates_hz", {})
    cam_rate = float(rates.get("cam", 1.0 / np.median(np.diff(log_.cam_t))))
    write_text_atomic(
        os.path.join(mav, "cam0", "sensor.yaml"),
        _sensor_yaml(
            "camera", "down-facing global-shutter camera", np.asarray(log_.B_T_C, dtype=np.float64),
            rate_hz=cam_rate, resolution=[int(log_.image_size[0]), int(log_.image_size[1])], camera_model="pinhole",
            intrinsics=[float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2])],
            distortion_model="radial-tangential", distortion_coefficients=[0.0, 0.0, 0.0, 0.0],
        ),
    )
    imu_ns = to_ns(log_.imu_t)
    imu_rate = float(rates.get("imu", 1.0 / np.median(np.diff(log_.imu_t))))
    write_text_atomic(os.path.join(mav, "imu0", "data.csv"), _csv_text(IMU_HEADER, imu_ns, np.hstack([log_.gyro, log_.accel])))
    imu_cfg = log_.meta.get("config", {}).get("imu", {})
    noise = {
        "gyroscope_noise_density": imu_cfg.get("gyro_noise_density"),
        "gyroscope_random_walk": imu_cfg.get("gyro_bias_walk"),
        "accelerometer_noise_density": imu_cfg.get("accel_noise_density"),
        "accelerometer_random_walk": imu_cfg.get("accel_bias_walk"),
    }
    write_text_atomic(
        os.path.join(mav, "imu0", "sensor.yaml"),
        _sensor_yaml("imu", "9-DoF IMU (gyro, accel; mag in mag0/)", np.eye(4), rate_hz=imu_rate,
                     **{k: v for k, v in noise.items() if v is not None}),
    )
    if log_.mag is not None:
        write_text_atomic(
            os.path.join(mav, "mag0", "data.csv"),
            _csv_text("#timestamp [ns],m_x,m_y,m_z [" + log_.meta.get("mag_unit", "any") + "]", imu_ns, log_.mag),
        )
    if len(log_.range_t):
        write_text_atomic(os.path.join(mav, "range0", "data.csv"), _csv_text("#timestamp [ns],range [m]", to_ns(log_.range_t), log_.range_m))
    if log_.gt_t is not None:
        cols = [log_.gt_pos, log_.gt_quat]
        if all(k in log_.meta for k in ("gt_vel", "gt_gyro_bias", "gt_accel_bias")):
            cols += [log_.meta["gt_vel"], log_.meta["gt_gyro_bias"], log_.meta["gt_accel_bias"]]
        write_text_atomic(
            os.path.join(mav, "state_groundtruth_estimate0", "data.csv"), _csv_text(GT_HEADER, to_ns(log_.gt_t), np.hstack(cols))
        )
    write_text_atomic(os.path.join(mav, "body.yaml"), "comment: 'body frame = imu0 frame (x forward, y left, z up)'\n")
    info = {
        "name": log_.name,
        "image_size": [int(log_.image_size[0]), int(log_.image_size[1])],
        "K": K.tolist(),
        "rates_hz": {k: float(v) for k, v in rates.items()},
        "mag_unit": log_.meta.get("mag_unit"),
    }
    info.update({k: log_.meta[k] for k in ("simulated", "trajectory", "seed", "camera_noise", "length_m", "paper_length_m") if k in log_.meta})
    write_text_atomic(os.path.join(mav, "prgflow.yaml"), yaml.safe_dump(info, sort_keys=False))


def read_csv(path: str, min_cols: int) -> tuple[np.ndarray, np.ndarray]:
    """A EuRoC CSV -> (int64 ns stamps [N], float values [N, k]); '#' lines skipped; NaN allowed; any bad line refused."""
    rows = read_csv_rows(path, min_cols)
    rows.refuse_bad("fix or delete that line")
    return rows.stamps, rows.values


def _sensor_rows(path: str, min_cols: int, what: str, sensor: str, policy: str, issues: dict) -> CsvRows:
    """Rows of a sensor CSV; bad lines refused (``policy == "refuse"``) or dropped and counted."""
    rows = read_csv_rows(path, min_cols, what)
    if policy == "refuse":
        rows.refuse_bad(f"fix or delete that line, or pass {hint('range' if sensor == 'range' else 'imu', 'skip')}")
    count_issue(issues, sensor, "samples_dropped", len(rows.bad))
    return rows


def find_mav_folder(path: str) -> str:
    """``path/mav0`` or ``path`` itself, whichever holds ``cam0/``; DataError otherwise."""
    if not os.path.exists(path):
        raise DataError(f"flight log {path} not found")
    if not os.path.isdir(path):
        raise DataError(f"{path} is a file, not a EuRoC/ASL folder (mav0/cam0/ or cam0/ inside)")
    for cand in (os.path.join(path, "mav0"), path):
        if os.path.isdir(os.path.join(cand, "cam0")):
            return cand
    found = sorted(os.listdir(path))
    shown = ", ".join(found[:8]) + (", ..." if len(found) > 8 else "") if found else "nothing"
    raise DataError(f"{path} is not a EuRoC/ASL folder: expected mav0/cam0/ or cam0/ inside, found {shown}")


class EurocFrames:
    """Lazy frame loader: ``i -> grey uint8 [h, w]`` (undistorted when the sensor.yaml has distortion).

    A frame that cannot be decoded, or is not ``size`` = (w, h), is a DataError
    naming its file (the pipeline refuses or skips it per the frame policy).
    """

    def __init__(self, paths: list[str], K: np.ndarray, dist: np.ndarray, size: tuple[int, int]) -> None:
        self.paths = paths
        self.size = size
        self.maps = None
        if np.any(dist != 0):
            self.maps = cv2.initUndistortRectifyMap(K, dist, None, K, size, cv2.CV_16SC2)

    def __call__(self, i: int) -> np.ndarray:
        img = cv2.imread(self.paths[i], cv2.IMREAD_GRAYSCALE)
        if img is None:
            raise DataError(f"cannot read frame {self.paths[i]}: missing or corrupt")
        if (img.shape[1], img.shape[0]) != tuple(self.size):
            raise DataError(f"frame {self.paths[i]} is {img.shape[1]}x{img.shape[0]} px, the camera's are {self.size[0]}x{self.size[1]}")
        if self.maps is not None:
            img = cv2.remap(img, self.maps[0], self.maps[1], cv2.INTER_LINEAR)
        return img


def _intrinsics(doc: dict, sensor_path: str) -> tuple[np.ndarray, np.ndarray]:
    if "intrinsics" not in doc:
        raise DataError(f"{sensor_path} is missing or has no 'intrinsics: [fu, fv, cu, cv]'; the camera intrinsics are needed")
    fu, fv, cu, cv = yaml_numbers(doc, "intrinsics", 4, sensor_path)[:4]
    if fu <= 0 or fv <= 0:
        raise DataError(f"{sensor_path}: 'intrinsics' [fu, fv, cu, cv] needs positive focal lengths, got {doc['intrinsics']!r}")
    K = np.array([[fu, 0.0, cu], [0.0, fv, cv], [0.0, 0.0, 1.0]])
    dist = yaml_numbers(doc, "distortion_coefficients", 4, sensor_path) if "distortion_coefficients" in doc else np.zeros(4)
    if doc.get("distortion_model", "radial-tangential") not in ("radial-tangential", "radtan", "plumb_bob", "none"):
        raise DataError(f"{sensor_path}: distortion model {doc['distortion_model']!r} is not supported (radial-tangential only)")
    return K, dist


def _camera_size(doc: dict, sensor_path: str, paths: list[str]) -> tuple[int, int]:
    """(w, h) from the sensor.yaml's ``resolution``, else from the first readable frame."""
    if "resolution" in doc:
        w, h = yaml_numbers(doc, "resolution", 2, sensor_path)[:2]
        if w < 1 or h < 1 or w != int(w) or h != int(h):
            raise DataError(f"{sensor_path}: 'resolution' must be two positive whole numbers [width, height], got {doc['resolution']!r}")
        return int(w), int(h)
    for p in paths:
        size = frame_size(p)
        if size is not None:
            return size
    return (0, 0)


def _frames(mav: str, policy: LogPolicy, issues: dict) -> tuple[np.ndarray, list[str], tuple[int, int], dict]:
    """Frame stamps (ns) and files of ``cam0/``: bad list lines and bad files refused or skipped."""
    csv_path = os.path.join(mav, "cam0", "data.csv")
    doc = load_yaml(os.path.join(mav, "cam0", "sensor.yaml"))
    stamps, names, bad = read_frame_list(csv_path)
    if bad and policy.frame == "refuse":
        n, why = bad[0]
        more = f" (and {len(bad) - 1} more bad lines)" if len(bad) > 1 else ""
        raise DataError(f"{csv_path}:{n}: {why}{more}; fix or delete that line, or pass {hint('frame', 'skip')}")
    count_issue(issues, "frame", "frames_skipped", len(bad))
    paths = [os.path.join(mav, "cam0", "data", n) for n in names]
    size = _camera_size(doc, os.path.join(mav, "cam0", "sensor.yaml"), paths)
    if size == (0, 0):
        raise DataError(f"{csv_path}: no listed frame can be read and cam0/sensor.yaml gives no 'resolution'; check the frames")
    problems = [(p, frame_problem(p, size)) for p in paths]
    broken = [(p, why) for p, why in problems if why is not None]
    if broken and policy.frame == "refuse":
        p, why = broken[0]
        more = f" ({len(broken)} of {len(paths)} frames listed in {csv_path} are bad)" if len(broken) > 1 else ""
        raise DataError(f"frame {p} is {why}{more}; fix or remove it, or pass {hint('frame', 'skip')}")
    count_issue(issues, "frame", "frames_skipped", len(broken))
    good = [k for k, (_p, why) in enumerate(problems) if why is None]
    if not good:
        raise DataError(f"{csv_path}: none of its {len(stamps) + len(bad)} frames is usable"
                        + (f" (first: {broken[0][0]} is {broken[0][1]})" if broken else ""))
    return np.asarray([stamps[k] for k in good], dtype=np.int64), [paths[k] for k in good], size, doc


def _read_camera(mav: str, policy: LogPolicy, issues: dict):
    cam_ns, paths, size, doc = _frames(mav, policy, issues)
    sensor_path = os.path.join(mav, "cam0", "sensor.yaml")
    K, dist = _intrinsics(doc, sensor_path)
    return cam_ns, paths, K, dist, size, yaml_T_BS(doc, sensor_path)


def _read_mag(mav: str, imu_t: np.ndarray, cam_t: np.ndarray, policy: LogPolicy, issues: dict) -> np.ndarray | None:
    mag_csv = os.path.join(mav, "mag0", "data.csv")
    if not os.path.exists(mag_csv):
        return None
    rows = _sensor_rows(mag_csv, 4, "a EuRoC magnetometer file (stamp,m_x,m_y,m_z)", "mag", policy.imu, issues)
    return mag_at_imu(imu_t, rows.stamps * 1e-9, rows.values, cam_t, policy, mag_csv, issues)


def _read_groundtruth(mav: str, meta: dict) -> tuple[np.ndarray | None, np.ndarray | None, np.ndarray | None]:
    for folder in GT_FOLDERS:
        gt_csv = os.path.join(mav, folder, "data.csv")
        if os.path.exists(gt_csv):
            gt_ns, gt = read_csv(gt_csv, 8)
            if gt.shape[1] >= 16:
                meta.update(gt_vel=gt[:, 7:10], gt_gyro_bias=gt[:, 10:13], gt_accel_bias=gt[:, 13:16])
            meta["gt_source"] = folder
            meta["sources"]["gt"] = gt_csv
            return gt_ns * 1e-9, gt[:, 0:3], gt[:, 3:7]
    return None, None, None


def read_euroc(path: str, policy: LogPolicy = LogPolicy()) -> FlightLog:
    """Read a EuRoC/ASL folder (ours or a real EuRoC MAV sequence) into a validated FlightLog.

    Damaged files are refused or repaired per sensor by ``policy``
    (:mod:`prgflow.logpolicy`); what was dropped is counted in ``issues``.
    """
    mav = find_mav_folder(path)
    issues: dict = {}
    cam_ns, frame_paths, K, dist, size, B_T_cam = _read_camera(mav, policy, issues)
    cam_t = cam_ns * 1e-9
    imu_csv = os.path.join(mav, "imu0", "data.csv")
    if not os.path.exists(imu_csv):
        raise DataError(f"{imu_csv} not found: odometry needs the IMU")
    imu_rows = _sensor_rows(imu_csv, 7, "a EuRoC IMU file (stamp,gyro x3,accel x3)", "imu", policy.imu, issues)
    imu_t = imu_rows.stamps * 1e-9
    B_T_imu = yaml_T_BS(load_yaml(os.path.join(mav, "imu0", "sensor.yaml")), imu_csv)
    sources = {"cam": os.path.join(mav, "cam0", "data.csv"), "imu": imu_csv}
    mag = _read_mag(mav, imu_t, np.sort(cam_t), policy, issues)
    if mag is not None:
        sources["mag"] = os.path.join(mav, "mag0", "data.csv")
    range_t, range_m = np.zeros(0), np.zeros(0)
    range_csv = os.path.join(mav, "range0", "data.csv")
    if os.path.exists(range_csv):
        rows = _sensor_rows(range_csv, 2, "a range file (stamp,range_m)", "range", policy.range, issues)
        range_t, range_m = rows.stamps * 1e-9, rows.values[:, 0]
        sources["range"] = range_csv
    info = load_yaml(os.path.join(mav, "prgflow.yaml"))
    meta: dict = {"source": "euroc", "path": mav, "distortion": dist.tolist()}
    meta.update({k: v for k, v in info.items() if k not in ("name", "K", "image_size")})
    meta["sources"] = sources
    gt_t, gt_pos, gt_quat = _read_groundtruth(mav, meta)
    name = str(info.get("name") or os.path.basename(os.path.dirname(os.path.abspath(mav))) or "euroc")
    flight = FlightLog(
        name=name,
        cam_t=cam_t,
        load_frame=EurocFrames(frame_paths, K, dist, size),
        K=K,
        B_T_C=np.linalg.inv(B_T_imu) @ B_T_cam,
        imu_t=imu_t,
        gyro=imu_rows.values[:, 0:3],
        accel=imu_rows.values[:, 3:6],
        mag=mag,
        range_t=range_t,
        range_m=range_m,
        gt_t=gt_t,
        gt_pos=gt_pos,
        gt_quat=gt_quat,
        image_size=size,
        meta=meta,
        issues=issues,
    )
    log.info("read EuRoC folder %s: %d frames, %d IMU samples", mav, len(flight), len(imu_t))
    return validate_log(flight, policy)
