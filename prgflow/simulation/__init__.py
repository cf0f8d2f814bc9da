"""Flight simulator and flight-log readers/writers (EuRoC/ASL folders, ROS bags)."""

from prgflow.simulation.euroc import read_euroc, write_euroc
from prgflow.simulation.flight import FlightConfig, simulate_flight
from prgflow.simulation.logs import LOG_FORMATS, BagTopics, open_log
from prgflow.simulation.rosbag import read_rosbag
from prgflow.simulation.trajectories import TRAJECTORIES, make_trajectory

__all__ = [
    "LOG_FORMATS",
    "TRAJECTORIES",
    "BagTopics",
    "FlightConfig",
    "make_trajectory",
    "open_log",
    "read_euroc",
    "read_rosbag",
    "simulate_flight",
    "write_euroc",
]
