"""Outputs of `hdes run` beyond its JSON lines: ROS 2 bags (`rosbag`) and rerun recordings (`rerun_recording`)."""
