"""ROS 2 node of the Foxglove package: the bridge of the system's topics to Foxglove."""
