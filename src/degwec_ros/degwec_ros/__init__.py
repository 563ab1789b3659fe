"""The shared ROS 2 layer of the DEG-WEC nodes.

Topic names and QoS, message encoding and decoding, sim time on the step grid, the
executor, parameter declaration and the node entry point: what every node of the other
packages uses and none owns.
"""
