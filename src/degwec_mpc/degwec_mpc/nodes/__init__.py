"""ROS 2 node of the MPC package: the receding-horizon controller node."""
