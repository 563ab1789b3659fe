# Parameters of the wave node (degwec-wave --ros-args --params-file wave.yaml).
# Generated from the node's parameter table; every key is declared by the node.
# Read-only parameters are fixed at start; the others may be changed at run time
# (ros2 param set /wave NAME VALUE); invalid values are refused with a reason.
/**:
  ros__parameters:
    use_sim_time: true            # the plant drives /clock
    topic_prefix: /degwec
    # ^ namespace prefix of all topics (read-only)
    step_s: 0.5
    # ^ forecast step = MPC step [s] (read-only)
    horizon_s: 60.0
    # ^ forecast horizon = MPC horizon [s] (read-only)
    params_file: ''
    # ^ model parameter YAML (for Gamma_F; empty = packaged) (read-only)
    wave_record: ''
    # ^ CSV of recorded excitation (time + torque columns); empty = Bretschneider generator (read-only)
    wave_column: ''
    # ^ column of wave_record, e.g. seed_4_Nm (read-only)
    wave_seed: 1
    # ^ seed of the generated sea (read-only)
    wave_scale: 1.0
    # ^ factor on the generated torque [-] (read-only)
    t0: 0.0
    # ^ start time on the wave's time axis [s] (sim time of step 0) (read-only)
    forecast_error: 0.0
    # ^ relative forecast error at the horizon end (0 = perfect) (read-only)
    forecast_seed: 0
    # ^ seed of the forecast error (read-only)
    publish_ahead: true
    # ^ on the state of t_k also publish the forecast of t_(k+1), so that it is waiting at the MPC when the plant gets there (saves a message hop per step in lockstep); the content is the same either way (read-only)
    status_every: 20
    # ^ publish wave/status every this many instants
    min_forecast_subscribers: 0
    # ^ answer instants only once wave/forecast has this many matched subscribers (the MPC, a recorder; at most 10 s after the start): a forecast sent before discovery has matched a reader is lost, and the loop then waits for the plant's state resend (read-only)
