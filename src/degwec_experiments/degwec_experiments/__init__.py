"""The paper's experiments as features: ground-truth OCP, horizon study, Pareto fronts and the
adaptive weight study, on a parallel, resumable case runner (:mod:`.sweep`).

Modules
-------
sweep          Case, run_cases (process pool or dask.distributed; resumable; atomic results)
ground_truth   the long-horizon OCP and the shrinking-horizon check
horizon_study  MPC horizons against the ground truth (MAE, L2, energy, solve time)
pareto         fixed-weight fronts
weight_study   the adaptive weight controller against the fixed-weight front
forecast_study closed loops with perfect, noisy and AR forecasts (energy, objective, skill)
estimation_study closed loops from measurements (sensors, Kalman filter) against full
               information (estimation errors, energy, damage)
plots          the figures
options        command-line options shared by the ``degwec`` experiment commands
"""
