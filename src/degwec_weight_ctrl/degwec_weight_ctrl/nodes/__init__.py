"""ROS 2 node of the supervisor package: the weight-index supervisor node."""
