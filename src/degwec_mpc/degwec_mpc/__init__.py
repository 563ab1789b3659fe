"""Receding-horizon multi-objective MPC of the DEG-WEC (CasADi) with its ROS 2 node."""
