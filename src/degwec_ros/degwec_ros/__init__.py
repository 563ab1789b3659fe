"""The shared ROS 2 layer of the DEG-WEC nodes.

Topic names and QoS, message encoding and decoding, the executor, parameter declaration and
the node entry point: what every node of the other packages uses and none owns.
"""
