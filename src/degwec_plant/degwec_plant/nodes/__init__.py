"""ROS 2 nodes of the plant package: the wave node and the plant node.

They are thin: the numerics are in the core modules of :mod:`degwec_plant`.
"""
