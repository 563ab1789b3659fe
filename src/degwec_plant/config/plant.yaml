# Parameters of the plant node (degwec-plant --ros-args --params-file plant.yaml).
# Generated from the node's parameter table; every key is declared by the node.
# Read-only parameters are fixed at start; the others may be changed at run time
# (ros2 param set /plant NAME VALUE); invalid values are refused with a reason.
/**:
  ros__parameters:
    use_sim_time: false           # the plant is the clock
    topic_prefix: /degwec
    # ^ namespace prefix of all topics (read-only)
    step_s: 0.5
    # ^ sampling period = MPC step [s] (read-only)
    duration_s: 600.0
    # ^ simulated time to run [s]; 0 = run until stopped (read-only)
    plant_mode: fine
    # ^ integrator: fine (sub-stepped) or nominal (MPC model) (read-only)
    substeps: 10
    # ^ RK4 sub-steps per period in fine mode (read-only)
    params_file: ''
    # ^ model parameter YAML (empty = packaged parameters) (read-only)
    initial_state: [0.0]
    # ^ [theta, delta, z1, z2, z3]; [0.0] = packaged default (read-only)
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
    time_mode: lockstep
    # ^ lockstep (wait for each plan) or realtime (read-only)
    realtime_factor: 1.0
    # ^ simulated seconds per wall second in realtime mode (read-only)
    plan_timeout_s: 10.0
    # ^ lockstep: wall time to wait for a plan before the safe input u = 0 is applied [s]
    resend_after_s: 1.0
    # ^ lockstep: republish the state once if no plan came within this wall time [s]
    min_state_subscribers: 2
    # ^ subscribers of plant/state to wait for before the first step (wave + mpc) (read-only)
    min_costs_subscribers: 1
    # ^ subscribers of plant/costs to wait for before the first step (weight_ctrl) (read-only)
    min_clock_subscribers: 0
    # ^ subscribers of /clock to wait for before the first step (read-only)
    min_status_subscribers: 0
    # ^ subscribers of plant/status to wait for before the first step (e.g. a run monitor, a recorder) (read-only)
    min_joint_states_subscribers: 0
    # ^ subscribers of plant/joint_states to wait for before the first step (e.g. a recorder) (read-only)
    hold: false
    # ^ true: pause before the next step (also before the first: a runner that starts every process at once releases the plant when the other nodes and its monitor are up); false: go on. While paused no timeout runs, and in real time the clock stops
    pause_at_step: -1
    # ^ once instant k = pause_at_step is published, set hold to true (the plant then waits before taking that step) and this back to -1; -1 = no pause to come
    start_timeout_s: 30.0
    # ^ start anyway after this wall time [s] (counted from the release of hold) (read-only)
    status_every_steps: 20
    # ^ publish plant/status every this many steps
    exit_on_finish: false
    # ^ true: end the process when the scenario is finished, once its readers have the final instant and status (a launch file ends with the plant); false: keep running until stopped (degwec run stops it) (read-only)
