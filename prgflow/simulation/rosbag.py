"""ROS 1 bags and ROS 2 bag folders -> FlightLog, through the pure-Python ``rosbags`` package.

Topics are named by the caller: an image topic (``sensor_msgs/Image`` or
``CompressedImage``), an IMU topic (``sensor_msgs/Imu``), and optionally a range
(``sensor_msgs/Range``), magnetometer (``sensor_msgs/MagneticField``) and camera
info (``sensor_msgs/CameraInfo``) topic.  Frames are decoded once to grey and
kept in a temporary memory-mapped file, so a long bag does not fill the RAM.

Convention:
    times are the messages' ``header.stamp`` in seconds (the bag's record time
    when a stamp is zero); one clock for all topics.  IMU readings are in the
    IMU message frame, taken as the body frame (REP-145: ``linear_acceleration``
    is specific force, +9.81 z when level).  ``B_T_C`` defaults to the
    down-facing mount of :data:`prgflow.simulation.camera.DOWNWARD_B_T_C`.
    Range readings outside ``[min_range, max_range]`` become NaN; the
    magnetometer (tesla) is interpolated to the IMU stamps.
"""

from __future__ import annotations

import logging
import os
import tempfile
import weakref
from pathlib import Path

import cv2
import numpy as np

from prgflow.errors import DataError, InputError, PRGFlowError
from prgflow.flightlog import FlightLog
from prgflow.logpolicy import LogPolicy, count_issue, hint, mag_at_imu
from prgflow.optional import require
from prgflow.registry import Registry
from prgflow.simulation.camera import DOWNWARD_B_T_C, intrinsics_from_fov
from prgflow.simulation.logcheck import validate_log

log = logging.getLogger(__name__)

IMAGE_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")

# Image.encoding -> (numpy dtype, channels, cv2 conversion to grey or None)
ENCODINGS: Registry[tuple] = Registry("image encoding")
for _name, _spec in {
    "mono8": (np.uint8, 1, None),
    "8UC1": (np.uint8, 1, None),
    "mono16": (np.uint16, 1, None),
    "16UC1": (np.uint16, 1, None),
    "rgb8": (np.uint8, 3, cv2.COLOR_RGB2GRAY),
    "bgr8": (np.uint8, 3, cv2.COLOR_BGR2GRAY),
    "rgba8": (np.uint8, 4, cv2.COLOR_RGBA2GRAY),
    "bgra8": (np.uint8, 4, cv2.COLOR_BGRA2GRAY),
}.items():
    ENCODINGS.add(_name, _spec)


def decode_image(msg: object, msgtype: str) -> np.ndarray:
    """A ``sensor_msgs`` Image / CompressedImage message -> grey uint8 ``[H, W]``."""
    if msgtype.endswith("CompressedImage"):
        img = cv2.imdecode(np.frombuffer(bytes(msg.data), np.uint8), cv2.IMREAD_GRAYSCALE)
        if img is None:
            raise DataError(f"cannot decode a CompressedImage of format {msg.format!r}")
        return img
    dtype, channels, conversion = ENCODINGS.get(msg.encoding)
    dt = np.dtype(dtype).newbyteorder(">" if msg.is_bigendian else "<")
    rows = np.frombuffer(bytes(msg.data), np.uint8).reshape(msg.height, msg.step)
    img = rows[:, : msg.width * channels * dt.itemsize].copy().view(dt).reshape(msg.height, msg.width, channels)
    if dt.itemsize == 2:
        img = (img.astype(np.float32) / 257.0 + 0.5).astype(np.uint8)
    img = np.ascontiguousarray(img.astype(np.uint8))
    return img[..., 0] if conversion is None else cv2.cvtColor(img, conversion)


def _stamp(msg: object, record_ns: int) -> float:
    header = getattr(msg, "header", None)
    if header is not None and (header.stamp.sec or header.stamp.nanosec):
        return header.stamp.sec + header.stamp.nanosec * 1e-9
    return record_ns * 1e-9


def _xyz(v: object) -> tuple[float, float, float]:
    return (v.x, v.y, v.z)


class BagFrames:
    """Grey frames in a temporary memory-mapped file, deleted with this object."""

    def __init__(self) -> None:
        fd, self.path = tempfile.mkstemp(prefix="prgflow-frames-", suffix=".u8")
        self._file = os.fdopen(fd, "wb")
        self.shape: tuple[int, int] | None = None
        self.count = 0
        self._map: np.ndarray | None = None
        weakref.finalize(self, _remove, self.path)

    def append(self, grey: np.ndarray) -> None:
        if self.shape is None:
            self.shape = grey.shape
        elif grey.shape != self.shape:
            raise DataError(f"image {self.count} is {grey.shape[1]}x{grey.shape[0]} px, the first was "
                            f"{self.shape[1]}x{self.shape[0]}; frames of one topic must share a size")
        self._file.write(np.ascontiguousarray(grey, np.uint8).tobytes())
        self.count += 1

    def close(self) -> None:
        self._file.close()
        if self.count:
            self._map = np.memmap(self.path, dtype=np.uint8, mode="r", shape=(self.count, *self.shape))

    def __call__(self, i: int) -> np.ndarray:
        if self._map is None or not 0 <= i < self.count:
            raise InputError(f"frame index {i} out of range: the bag has {self.count} frames")
        return np.array(self._map[i])


def _remove(path: str) -> None:
    if os.path.exists(path):
        os.unlink(path)


class UndistortedFrames:
    def __init__(self, frames: BagFrames, K: np.ndarray, dist: np.ndarray) -> None:
        self.frames = frames
        h, w = frames.shape
        self.maps = cv2.initUndistortRectifyMap(K, dist, None, K, (w, h), cv2.CV_16SC2)

    def __call__(self, i: int) -> np.ndarray:
        return cv2.remap(self.frames(i), self.maps[0], self.maps[1], cv2.INTER_LINEAR)


def _camera_info(msg: object) -> tuple[np.ndarray, np.ndarray]:
    k = getattr(msg, "k", None)
    k = getattr(msg, "K") if k is None else k
    d = getattr(msg, "d", None)
    d = getattr(msg, "D", np.zeros(0)) if d is None else d
    return np.asarray(k, dtype=np.float64).reshape(3, 3), np.asarray(d, dtype=np.float64)


def _open_reader(path: str):
    """An opened ``rosbags`` AnyReader of ``path``; DataError when it is not a readable bag."""
    highlevel = require("rosbags.highlevel", "reading ROS bags", DataError)
    from rosbags.typesys import Stores, get_typestore

    try:
        reader = highlevel.AnyReader([Path(path)], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
        reader.open()
    except Exception as err:  # noqa: BLE001 - any failure here means "not a bag we can read"
        why = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise DataError(f"{path} is not a readable ROS 1 bag or ROS 2 bag folder ({why}); check the file") from None
    return reader


def _check_topics(path: str, reader: object, wanted: dict) -> None:
    topics = reader.topics
    listing = ", ".join(f"{t} [{info.msgtype}]" for t, info in sorted(topics.items())) or "none"
    for role, (topic, types) in wanted.items():
        if topic not in topics:
            raise DataError(f"{path}: {role} topic {topic!r} not found; the bag has: {listing}")
        if topics[topic].msgtype not in types:
            raise DataError(f"{path}: {role} topic {topic!r} is {topics[topic].msgtype}, expected {' or '.join(types)}")


def _image(msg: object, msgtype: str, frames: BagFrames, policy: LogPolicy, where: str, issues: dict) -> bool:
    """Decode one image into ``frames``; False when it is bad and the frame policy skips it."""
    try:
        frames.append(decode_image(msg, msgtype))
        return True
    except (DataError, ValueError, cv2.error) as err:
        if policy.frame == "refuse":
            raise DataError(f"{where}: {err}; pass {hint('frame', 'skip')} to leave such frames out") from None
        count_issue(issues, "frame", "frames_skipped", 1)
        return False


def read_rosbag(
    path: str,
    image_topic: str,
    imu_topic: str,
    range_topic: str | None = None,
    mag_topic: str | None = None,
    camera_info_topic: str | None = None,
    K: np.ndarray | None = None,
    diag_fov_deg: float | None = None,
    B_T_C: np.ndarray | None = None,
    policy: LogPolicy = LogPolicy(),
) -> FlightLog:
    """Read a ROS 1 ``.bag`` or a ROS 2 bag folder into a validated FlightLog.

    Intrinsics come from ``camera_info_topic``, else ``K`` (3x3 pixels), else
    ``diag_fov_deg`` (square pixels, centred principal point); a file that is
    not a bag, a missing topic or a topic of the wrong type is a
    :class:`DataError` (the latter two list the bag's topics).  Damaged data
    is refused or repaired per sensor by ``policy`` (:mod:`prgflow.logpolicy`).
    """
    if not os.path.exists(path):
        raise DataError(f"bag {path} not found")
    wanted = {"image": (image_topic, IMAGE_TYPES), "imu": (imu_topic, ("sensor_msgs/msg/Imu",))}
    for role, topic, types in (
        ("range", range_topic, ("sensor_msgs/msg/Range",)),
        ("mag", mag_topic, ("sensor_msgs/msg/MagneticField",)),
        ("camera_info", camera_info_topic, ("sensor_msgs/msg/CameraInfo",)),
    ):
        if topic:
            wanted[role] = (topic, types)
    reader = _open_reader(path)
    issues: dict = {}
    try:
        _check_topics(path, reader, wanted)
        if K is None and diag_fov_deg is None and not camera_info_topic:
            raise InputError(f"{path}: camera intrinsics unknown: name a camera_info topic, or give K or the diagonal field of view")
        role_of = {topic: role for role, (topic, _t) in wanted.items()}
        conns = [c for c in reader.connections if c.topic in role_of]
        frames = BagFrames()
        cam_t, imu_t, imu, range_t, range_m, mag_t, mag, infos = [], [], [], [], [], [], [], []
        try:
            for conn, record_ns, raw in reader.messages(connections=conns):
                msg = reader.deserialize(raw, conn.msgtype)
                role, t = role_of[conn.topic], _stamp(msg, record_ns)
                if role == "image":
                    if _image(msg, conn.msgtype, frames, policy, f"{path} topic {conn.topic!r} at t={t:.6f} s", issues):
                        cam_t.append(t)
                elif role == "imu":
                    imu_t.append(t)
                    imu.append(_xyz(msg.angular_velocity) + _xyz(msg.linear_acceleration))
                elif role == "range":
                    r = float(msg.range)
                    range_t.append(t)
                    range_m.append(r if msg.min_range <= r <= msg.max_range else np.nan)
                elif role == "mag":
                    mag_t.append(t)
                    mag.append(_xyz(msg.magnetic_field))
                elif not infos:
                    infos.append(_camera_info(msg))
        except PRGFlowError:
            raise
        except Exception as err:  # noqa: BLE001 - a damaged chunk or message inside the bag
            why = str(err).splitlines()[0] if str(err) else type(err).__name__
            raise DataError(f"{path}: the bag is damaged and cannot be read to the end ({why})") from None
    finally:
        reader.close()
    frames.close()
    for role, stamps in (("image", cam_t), ("imu", imu_t)):
        if not stamps:
            raise DataError(f"{path}: the {role} topic {wanted[role][0]!r} has no messages")
    dist = np.zeros(0)
    if infos:
        K, dist = infos[0]
    elif camera_info_topic:
        raise DataError(f"{path}: camera info topic {camera_info_topic!r} has no messages")
    elif K is None:
        K = intrinsics_from_fov(frames.shape[1], frames.shape[0], diag_fov_deg)
    imu_arr = np.asarray(imu, dtype=np.float64)
    imu_t_arr = np.asarray(imu_t)
    mag_arr = None
    if mag_topic:
        if not mag:
            raise DataError(f"{path}: the magnetometer topic {mag_topic!r} has no messages")
        mag_arr = mag_at_imu(imu_t_arr, np.asarray(mag_t), np.asarray(mag, dtype=np.float64), np.sort(np.asarray(cam_t)),
                             policy, f"{path} topic {mag_topic!r}", issues)
    load = UndistortedFrames(frames, K, dist) if np.any(dist != 0) else frames
    flight = FlightLog(
        name=os.path.basename(os.path.normpath(path)),
        cam_t=np.asarray(cam_t),
        load_frame=load,
        K=np.asarray(K, dtype=np.float64),
        B_T_C=DOWNWARD_B_T_C.copy() if B_T_C is None else np.asarray(B_T_C, dtype=np.float64),
        imu_t=imu_t_arr,
        gyro=imu_arr[:, :3],
        accel=imu_arr[:, 3:],
        mag=mag_arr,
        range_t=np.asarray(range_t, dtype=np.float64),
        range_m=np.asarray(range_m, dtype=np.float64),
        image_size=(frames.shape[1], frames.shape[0]),
        meta={"source": "rosbag", "path": path, "topics": {r: t for r, (t, _ty) in wanted.items()}, "mag_unit": "T",
              "B_T_C_assumed": B_T_C is None, "frames": frames,
              "sources": {{"image": "cam"}.get(r, r): f"{path} topic {t!r}" for r, (t, _ty) in wanted.items()}},
        issues=issues,
    )
    log.info("read bag %s: %d frames, %d IMU samples, %d range readings", path, len(cam_t), len(imu_t), len(range_t))
    return validate_log(flight, policy)
