"""State and excitation estimation of the DEG-WEC flap from what a device measures: a Kalman
filter on the flap model augmented with an excitation model (pure core), and its node."""
