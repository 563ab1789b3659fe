# Parameters of the plant node (degwec-plant --ros-args --params-file plant.yaml); every value is
# the node's default.
# Written by tools/param_tables.py from the node's parameter table (PARAMS of
# degwec_plant.nodes.plant_node): change the table, then run tools/param_tables.py --write.
# Live parameters (plan_timeout_s, resend_after_s, hold, pause_at_step, status_every_steps) may be
# changed at run time (ros2 param set /plant NAME VALUE), the others are fixed at start; an invalid
# value is refused with a reason.
/**:
  ros__parameters:
    # the plant is the clock (bool)
    use_sim_time: false
    # namespace prefix of all topics (string, read-only)
    topic_prefix: /degwec
    # sampling period = MPC step [s] (double, 0.001 .. 60, read-only)
    step_s: 0.5
    # simulated time to run [s]; 0 = run until stopped (double, >= 0, read-only)
    duration_s: 600.0
    # integrator: fine (sub-stepped) or nominal (MPC model) (string, one of fine, nominal,
    # read-only)
    plant_mode: fine
    # RK4 sub-steps per period in fine mode (integer, 1 .. 10000, read-only)
    substeps: 10
    # model parameter YAML (empty = packaged parameters) (string, read-only)
    params_file: ''
    # [theta, delta, z1, z2, z3]; [0.0] = packaged default (double[], read-only)
    initial_state: [0.0]
    # model parameters of the plant that differ from the controller's, as name=factor,... (e.g.
    # capacitance_C0=1.1); empty = none (string, read-only)
    plant_params: ''
    # publish what the sensors measure on plant/measurements (angle, velocity, applied input at
    # sensor_rate_hz) for an estimator (bool, read-only)
    sensors: false
    # sampling rate of the sensors [Hz] (a whole number of samples per step) (double,
    # 0.001 .. 100000, read-only)
    sensor_rate_hz: 20.0
    # standard deviation of the angle sensor's noise [deg] (double, >= 0, read-only)
    angle_noise_deg: 0.01
    # standard deviation of the velocity sensor's noise [deg/s]; negative = no velocity sensor
    # (double, read-only)
    velocity_noise_deg_s: 0.05
    # seed of the sensor noise (integer, >= 0, read-only)
    sensor_seed: 0
    # subscribers of plant/measurements to wait for before the first step (the estimator) (integer,
    # 0 .. 100, read-only)
    min_measurements_subscribers: 0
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
    # lockstep (wait for each plan) or realtime (string, one of lockstep, realtime, read-only)
    time_mode: lockstep
    # simulated seconds per wall second in realtime mode (double, 0.001 .. 10000, read-only)
    realtime_factor: 1.0
    # lockstep: wall time to wait for a plan before the safe input u = 0 is applied [s] (double,
    # 0.001 .. 3600, live)
    plan_timeout_s: 10.0
    # lockstep: republish the state once if no plan came within this wall time [s] (double,
    # 0.001 .. 3600, live)
    resend_after_s: 1.0
    # subscribers of plant/state to wait for before the first step (wave + mpc) (integer, 0 .. 100,
    # read-only)
    min_state_subscribers: 2
    # subscribers of plant/costs to wait for before the first step (weight_ctrl) (integer,
    # 0 .. 100, read-only)
    min_costs_subscribers: 1
    # subscribers of /clock to wait for before the first step (integer, 0 .. 100, read-only)
    min_clock_subscribers: 0
    # subscribers of plant/status to wait for before the first step (e.g. a run monitor, a
    # recorder) (integer, 0 .. 100, read-only)
    min_status_subscribers: 0
    # subscribers of plant/joint_states to wait for before the first step (e.g. a recorder)
    # (integer, 0 .. 100, read-only)
    min_joint_states_subscribers: 0
    # true: pause before the next step (also before the first: a runner that starts every process
    # at once releases the plant when the other nodes and its monitor are up); false: go on. While
    # paused no timeout runs, and in real time the clock stops (bool, live)
    hold: false
    # once instant k = pause_at_step is published, set hold to true (the plant then waits before
    # taking that step) and this back to -1; -1 = no pause to come (integer, >= -1, live)
    pause_at_step: -1
    # start anyway after this wall time [s] (counted from the release of hold) (double, >= 0,
    # read-only)
    start_timeout_s: 30.0
    # publish plant/status every this many steps (integer, 1 .. 1000000, live)
    status_every_steps: 20
    # true: end the process when the scenario is finished, once its readers have the final instant
    # and status (a launch file ends with the plant); false: keep running until stopped (degwec run
    # stops it) (bool, read-only)
    exit_on_finish: false
