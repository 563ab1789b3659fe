"""DEG-WEC flap model, integrator, seas and forecasters (pure core).

The wave and plant ROS 2 nodes are in :mod:`degwec_plant.nodes`.
"""
