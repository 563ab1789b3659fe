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
    # start time on the wave's time axis [s] (sim time of step 0) (double, read-only)
    t0: 0.0
    # relative forecast error at the horizon end (0 = perfect) (double, 0 .. 10, read-only)
    forecast_error: 0.0
    # seed of the forecast error (integer, >= 0, read-only)
    forecast_seed: 0
    # on the state of t_k also publish the forecast of t_(k+1), so that it is waiting at the MPC
    # when the plant gets there (saves a message hop per step in lockstep); the content is the same
    # either way (bool, read-only)
    publish_ahead: true
    # publish wave/status every this many instants (integer, >= 1, live)
    status_every: 20
    # answer instants only once wave/forecast has this many matched subscribers (the MPC, a
    # recorder; at most 10 s after the start): a forecast sent before discovery has matched a
    # reader is lost, and the loop then waits for the plant's state resend (integer, 0 .. 100,
    # read-only)
    min_forecast_subscribers: 0
