"""ROS 2 nodes of the bring-up package: the recorder and the replay (MCAP bags)."""
