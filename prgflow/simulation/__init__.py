"""Flight simulator and flight-log readers/writers (EuRoC/ASL folders, ROS bags)."""
