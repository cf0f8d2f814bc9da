"""Open any supported flight log by path: EuRoC/ASL folders and ROS 1/ROS 2 bags.

Formats are a registry of ``(detect(path) -> bool, open(path, topics) -> FlightLog)``;
``open_log`` tries them by name (their detectors do not overlap).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Callable

import numpy as np

from prgflow.errors import DataError
from prgflow.flightlog import FlightLog
from prgflow.logpolicy import LogPolicy
from prgflow.registry import Registry
from prgflow.simulation.euroc import find_mav_folder, read_euroc
from prgflow.simulation.rosbag import read_rosbag


@dataclass(frozen=True)
class BagTopics:
    """Topic names for bag logs (EuRoC folders ignore them)."""

    image: str = "/camera/image_raw"
    imu: str = "/imu"
    range: str | None = None
    mag: str | None = None
    camera_info: str | None = None
    K: np.ndarray | None = None  # intrinsics when there is no camera_info topic
    diag_fov_deg: float | None = None  # or K from the diagonal field of view


@dataclass(frozen=True)
class LogFormat:
    name: str
    detect: Callable[[str], bool]
    open: Callable[[str, BagTopics, LogPolicy], FlightLog]


LOG_FORMATS: Registry[LogFormat] = Registry("log format")


def _is_euroc(path: str) -> bool:
    try:
        find_mav_folder(path)
        return True
    except DataError:
        return False


def _is_bag(path: str) -> bool:
    ros1 = os.path.isfile(path) and path.endswith(".bag")
    ros2 = os.path.isdir(path) and os.path.isfile(os.path.join(path, "metadata.yaml"))
    return ros1 or ros2


LOG_FORMATS.add("euroc", LogFormat("euroc", _is_euroc, lambda p, _t, policy: read_euroc(p, policy)))
LOG_FORMATS.add(
    "rosbag",
    LogFormat(
        "rosbag",
        _is_bag,
        lambda p, t, policy: read_rosbag(p, t.image, t.imu, range_topic=t.range, mag_topic=t.mag, camera_info_topic=t.camera_info,
                                         K=t.K, diag_fov_deg=t.diag_fov_deg, policy=policy),
    ),
)


def open_log(path: str, topics: BagTopics = BagTopics(), policy: LogPolicy = LogPolicy()) -> FlightLog:
    """Read the flight log at ``path`` in whichever registered format it is.

    Damaged data is refused or repaired per sensor by ``policy``
    (:mod:`prgflow.logpolicy`); the returned log's ``issues`` count what was.
    """
    if not os.path.exists(path):
        raise DataError(f"flight log {path} not found")
    for name in LOG_FORMATS:
        fmt = LOG_FORMATS.get(name)
        if fmt.detect(path):
            return fmt.open(path, topics, policy)
    raise DataError(
        f"{path} is neither a EuRoC/ASL folder (mav0/cam0/ or cam0/) nor a ROS bag (.bag file or a folder with metadata.yaml)"
    )
