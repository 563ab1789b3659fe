"""DEG-WEC flap model, wave excitation and forecast (pure core), wave and plant ROS 2 nodes."""
