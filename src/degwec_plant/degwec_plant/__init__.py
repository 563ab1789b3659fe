"""DEG-WEC flap model, wave excitation and forecast (pure core) with the wave and plant ROS 2 nodes."""
