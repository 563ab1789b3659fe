# Parameters of the wave node (degwec-wave --ros-args --params-file wave.yaml); every value is the
# node's default.
# Written by tools/param_tables.py from the node's parameter table (PARAMS of
# degwec_plant.nodes.wave_node): change the table, then run tools/param_tables.py --write.
# Live parameters (status_every) may be changed at run time (ros2 param set /wave NAME VALUE), the
# others are fixed at start; an invalid value is refused with a reason.
/**:
  ros__parameters:
    # the plant drives /clock (bool)
    use_sim_time: true
    # namespace prefix of all topics (string, read-only)
    topic_prefix: /degwec
    # forecast step = MPC step [s] (double, 0.001 .. 60, read-only)
    step_s: 0.5
    # forecast horizon = MPC horizon [s] (double, 0.001 .. 36000, read-only)
    horizon_s: 60.0
    # model parameter YAML (for Gamma_F; empty = packaged) (string, read-only)
    params_file: ''
    # CSV of recorded excitation (time + torque columns); empty = Bretschneider generator (string,
    # read-only)
    wave_record: ''
    # column of wave_record, e.g. seed_4_Nm (string, read-only)
    wave_column: ''
    # seed of the generated sea (integer, >= 0, read-only)
    wave_seed: 1
    # factor on the generated torque [-] (double, >= 0, read-only)
    wave_scale: 1.0
    # YAML or CSV of sea states (t_s, Hs_m, Tp_s) the generated sea follows; empty = stationary sea
    # (string, read-only)
    sea_schedule: ''
    # start time on the wave's time axis [s] (sim time of step 0) (double, read-only)
    t0: 0.0
    # forecast model: perfect, noisy (perfect plus a random walk of forecast_error) or ar (causal:
    # an AR model of the past, ar_*); empty: noisy if forecast_error > 0, else perfect (string,
    # perfect, noisy, ar or empty, read-only)
    forecast: ''
    # noisy: relative forecast error at the horizon end (double, 0 .. 10, read-only)
    forecast_error: 0.0
    # noisy: seed of the forecast error (integer, >= 0, read-only)
    forecast_seed: 0
    # ar: number of AR coefficients (integer, 1 .. 10000, read-only)
    ar_order: 48
    # ar: fit window of past data [s] (at least 3 x ar_order x ar_fit_interval_s) (double, >=
    # 0.001, read-only)
    ar_window_s: 300.0
    # ar: sampling interval of the AR model [s] (double, >= 0.001, read-only)
    ar_fit_interval_s: 0.5
    # ar: the model is refitted at every multiple of this time [s] (double, >= 0.001, read-only)
    ar_refit_interval_s: 30.0
    # ar: ridge term of the fit, relative to the mean diagonal of the normal equations (double,
    # 1e-300 .. 1, read-only)
    ar_ridge: 1.0e-10
    # on the state of t_k also publish the forecast of t_(k+1), so that it is waiting at the MPC
    # when the plant gets there (saves a message hop per step in lockstep); the content is the same
    # either way.  Not with forecast ar: a causal forecast of t_(k+1) needs d(t_(k+1)), so the
    # state of t_k is answered with the forecast of t_k only (bool, read-only)
    publish_ahead: true
    # the instants to answer: plant/state (the plant's) or estimator/state (the estimator's; the ar
    # forecast then fits on the estimated excitation) (string, one of plant/state, estimator/state,
    # read-only)
    state_topic: plant/state
    # publish wave/status every this many instants (integer, >= 1, live)
    status_every: 20
    # step index of the run's final instant (its end state, k = n_steps): a status goes out for it
    # too, so that the last one carries the final figures; -1: none (integer, >= -1, read-only)
    final_step: -1
    # answer instants only once wave/forecast has this many matched subscribers (the MPC, a
    # recorder; at most 10 s after the start): a forecast sent before discovery has matched a
    # reader is lost, and the loop then waits for the plant's state resend (integer, 0 .. 100,
    # read-only)
    min_forecast_subscribers: 0
