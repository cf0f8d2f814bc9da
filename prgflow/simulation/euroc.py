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
from typing import Callable

import cv2
import numpy as np
import yaml

from prgflow.errors import DataError
from prgflow.flightlog import FlightLog
from prgflow.io_utils import atomic_path, write_text_atomic
from prgflow.simulation.logcheck import validate_log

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


def write_euroc(log_: FlightLog, path: str, progress: Callable[[int, int], None] | None = None) -> str:
    """Write ``log_`` as a EuRoC/ASL folder ``path/mav0``; returns that folder.

    ``progress(done, total)`` is called after every frame (the CLI shows a bar).
    """
    mav = os.path.join(path, "mav0")
    os.makedirs(os.path.join(mav, "cam0", "data"), exist_ok=True)
    cam_ns = to_ns(log_.cam_t)
    names = []
    for i, stamp in enumerate(cam_ns):
        name = f"{stamp}.png"
        with atomic_path(os.path.join(mav, "cam0", "data", name)) as tmp:
            if not cv2.imwrite(tmp, log_.load_frame(i)):
                raise DataError(f"cannot write frame {i} to {path}: is the disk full or read-only?")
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
    return mav


def read_csv(path: str, min_cols: int) -> tuple[np.ndarray, np.ndarray]:
    """A EuRoC CSV -> (int64 ns stamps [N], float values [N, k]); '#' lines skipped; NaN allowed."""
    if not os.path.isfile(path):
        raise DataError(f"{path} not found")
    stamps, rows = [], []
    with open(path, encoding="utf-8") as f:
        for lineno, line in enumerate(f, 1):
            line = line.strip()
            if not line or line.startswith("#"):
                continue
            parts = line.split(",")
            try:
                stamps.append(int(parts[0]))
                rows.append([float(x) for x in parts[1:]])
            except ValueError:
                raise DataError(f"{path}:{lineno}: not a number in {line!r}") from None
            if len(rows[-1]) < min_cols - 1 or len(rows[-1]) != len(rows[0]):
                raise DataError(f"{path}:{lineno}: expected {max(min_cols, len(rows[0]) + 1)} columns, got {len(parts)}")
    if not stamps:
        raise DataError(f"{path} has no data rows")
    return np.asarray(stamps, dtype=np.int64), np.asarray(rows, dtype=np.float64)


def _load_yaml(path: str) -> dict:
    if not os.path.isfile(path):
        return {}
    with open(path, encoding="utf-8") as f:
        text = f.read()
    # OpenCV-style YAML files start with a %YAML:1.0 directive PyYAML rejects
    text = "\n".join(line for line in text.splitlines() if not line.startswith("%YAML"))
    try:
        return yaml.safe_load(text) or {}
    except yaml.YAMLError as err:
        raise DataError(f"{path} is not valid YAML: {err}") from None


def _T_BS(doc: dict, path: str) -> np.ndarray:
    if "T_BS" not in doc:
        return np.eye(4)
    data = doc["T_BS"]["data"] if isinstance(doc["T_BS"], dict) else doc["T_BS"]
    T = np.asarray(data, dtype=np.float64)
    if T.size != 16:
        raise DataError(f"{path}: T_BS must have 16 numbers, got {T.size}")
    return T.reshape(4, 4)


def find_mav_folder(path: str) -> str:
    """``path/mav0`` or ``path`` itself, whichever holds ``cam0/``; DataError otherwise."""
    for cand in (os.path.join(path, "mav0"), path):
        if os.path.isdir(os.path.join(cand, "cam0")):
            return cand
    found = sorted(os.listdir(path)) if os.path.isdir(path) else None
    raise DataError(
        f"{path} is not a EuRoC/ASL folder: expected mav0/cam0/ or cam0/ inside, found {found if found is not None else 'no folder'}"
    )


class EurocFrames:
    """Lazy frame loader: ``i -> grey uint8`` (undistorted when the sensor.yaml has distortion)."""

    def __init__(self, paths: list[str], K: np.ndarray, dist: np.ndarray, size: tuple[int, int]) -> None:
        self.paths = paths
        self.maps = None
        if np.any(dist != 0):
            self.maps = cv2.initUndistortRectifyMap(K, dist, None, K, size, cv2.CV_16SC2)

    def __call__(self, i: int) -> np.ndarray:
        img = cv2.imread(self.paths[i], cv2.IMREAD_GRAYSCALE)
        if img is None:
            raise DataError(f"cannot read frame {self.paths[i]}: missing or corrupt")
        if self.maps is not None:
            img = cv2.remap(img, self.maps[0], self.maps[1], cv2.INTER_LINEAR)
        return img


def _read_camera(mav: str) -> tuple[np.ndarray, list[str], np.ndarray, np.ndarray, tuple[int, int], np.ndarray]:
    sensor_path = os.path.join(mav, "cam0", "sensor.yaml")
    doc = _load_yaml(sensor_path)
    if "intrinsics" not in doc:
        raise DataError(f"{sensor_path} is missing or has no 'intrinsics: [fu, fv, cu, cv]'; the camera intrinsics are needed")
    fu, fv, cu, cv = (float(v) for v in doc["intrinsics"][:4])
    K = np.array([[fu, 0.0, cu], [0.0, fv, cv], [0.0, 0.0, 1.0]])
    dist = np.asarray(doc.get("distortion_coefficients", [0, 0, 0, 0]), dtype=np.float64)
    if doc.get("distortion_model", "radial-tangential") not in ("radial-tangential", "radtan", "plumb_bob", "none"):
        raise DataError(f"{sensor_path}: distortion model {doc['distortion_model']!r} is not supported (radial-tangential only)")
    csv_path = os.path.join(mav, "cam0", "data.csv")
    if not os.path.isfile(csv_path):
        raise DataError(f"{csv_path} not found: a EuRoC camera folder lists its frames there")
    stamps, names = [], []
    with open(csv_path, encoding="utf-8") as f:
        for line in f:
            line = line.strip()
            if line and not line.startswith("#"):
                stamp, _, name = line.partition(",")
                stamps.append(int(stamp))
                names.append(name.strip())
    paths = [os.path.join(mav, "cam0", "data", n) for n in names]
    missing = [p for p in paths if not os.path.isfile(p)]
    if missing:
        raise DataError(f"{len(missing)} frames listed in {csv_path} are missing, first {missing[0]}")
    if "resolution" in doc:
        size = (int(doc["resolution"][0]), int(doc["resolution"][1]))
    else:
        first = cv2.imread(paths[0], cv2.IMREAD_GRAYSCALE) if paths else None
        size = (first.shape[1], first.shape[0]) if first is not None else (0, 0)
    return np.asarray(stamps, dtype=np.int64), paths, K, dist, size, _T_BS(doc, sensor_path)


def read_euroc(path: str) -> FlightLog:
    """Read a EuRoC/ASL folder (ours or a real EuRoC MAV sequence) into a validated FlightLog."""
    mav = find_mav_folder(path)
    cam_ns, frame_paths, K, dist, size, B_T_cam = _read_camera(mav)
    imu_csv = os.path.join(mav, "imu0", "data.csv")
    if not os.path.isfile(imu_csv):
        raise DataError(f"{imu_csv} not found: odometry needs the IMU")
    imu_ns, imu = read_csv(imu_csv, 7)
    B_T_imu = _T_BS(_load_yaml(os.path.join(mav, "imu0", "sensor.yaml")), imu_csv)
    imu_t = imu_ns * 1e-9
    mag = None
    mag_csv = os.path.join(mav, "mag0", "data.csv")
    if os.path.isfile(mag_csv):
        mag_ns, mag_vals = read_csv(mag_csv, 4)
        mag = mag_vals[:, :3] if np.array_equal(mag_ns, imu_ns) else np.stack(
            [np.interp(imu_t, mag_ns * 1e-9, mag_vals[:, k]) for k in range(3)], axis=1
        )
    range_t, range_m = np.zeros(0), np.zeros(0)
    range_csv = os.path.join(mav, "range0", "data.csv")
    if os.path.isfile(range_csv):
        r_ns, r_vals = read_csv(range_csv, 2)
        range_t, range_m = r_ns * 1e-9, r_vals[:, 0]
    info = _load_yaml(os.path.join(mav, "prgflow.yaml"))
    meta: dict = {"source": "euroc", "path": mav, "distortion": dist.tolist()}
    meta.update({k: v for k, v in info.items() if k not in ("name", "K", "image_size")})
    gt_t = gt_pos = gt_quat = None
    for folder in GT_FOLDERS:
        gt_csv = os.path.join(mav, folder, "data.csv")
        if os.path.isfile(gt_csv):
            gt_ns, gt = read_csv(gt_csv, 8)
            gt_t, gt_pos, gt_quat = gt_ns * 1e-9, gt[:, 0:3], gt[:, 3:7]
            if gt.shape[1] >= 16:
                meta.update(gt_vel=gt[:, 7:10], gt_gyro_bias=gt[:, 10:13], gt_accel_bias=gt[:, 13:16])
            meta["gt_source"] = folder
            break
    name = str(info.get("name") or os.path.basename(os.path.dirname(os.path.abspath(mav))) or "euroc")
    flight = FlightLog(
        name=name,
        cam_t=cam_ns * 1e-9,
        load_frame=EurocFrames(frame_paths, K, dist, size),
        K=K,
        B_T_C=np.linalg.inv(B_T_imu) @ B_T_cam,
        imu_t=imu_t,
        gyro=imu[:, 0:3],
        accel=imu[:, 3:6],
        mag=mag,
        range_t=range_t,
        range_m=range_m,
        gt_t=gt_t,
        gt_pos=gt_pos,
        gt_quat=gt_quat,
        image_size=size,
        meta=meta,
    )
    log.info("read EuRoC folder %s: %d frames, %d IMU samples", mav, len(flight), len(imu_t))
    return validate_log(flight)
