# Parameters of the mpc node (degwec-mpc --ros-args --params-file mpc.yaml); every value is the
# node's default.
# Written by tools/param_tables.py from the node's parameter table (PARAMS of
# degwec_mpc.nodes.mpc_node): change the table, then run tools/param_tables.py --write.
# Live parameters (wait_for_weights, weights_timeout_s, default_w2) may be changed at run time
# (ros2 param set /mpc NAME VALUE), the others are fixed at start; an invalid value is refused with
# a reason.
/**:
  ros__parameters:
    # the plant drives /clock (bool)
    use_sim_time: true
    # namespace prefix of all topics (string, read-only)
    topic_prefix: /degwec
    # prediction horizon N * step [s] (double, 0.001 .. 36000, read-only)
    horizon_s: 60.0
    # OCP step = sampling period [s] (double, 0.001 .. 60, read-only)
    step_s: 0.5
    # sim time of step 0 [s] (double, read-only)
    t0: 0.0
    # the last instant k that gets a plan (the scenario's last period); the state of a later
    # instant is the run's end state and is not solved; -1: every instant (integer, >= -1,
    # read-only)
    last_step: -1
    # model parameter YAML (empty = packaged parameters) (string, read-only)
    params_file: ''
    # where the initial state of each solve comes from: plant/state (the plant's full state) or
    # estimator/state (the estimator's; an estimate that is not valid gets the fallback plan)
    # (string, one of plant/state, estimator/state, read-only)
    state_topic: plant/state
    # solve only once the weights stamped t_k arrived (lockstep with the supervisor); false: use
    # the latest weights (bool, live)
    wait_for_weights: true
    # lockstep: wall time to wait for the weights of t_k once state and forecast are there; then
    # solve with the last weights and stop waiting until the supervisor is heard again [s] (double,
    # 0.001 .. 3600, live)
    weights_timeout_s: 2.0
    # damage weight used until the first weights message (double, 0 .. 1, live)
    default_w2: 0.4
    # the solver's iteration limit per solve (integer, 1 .. 100000, read-only)
    max_iter: 3000
    # IPOPT's own CPU-time limit per solve [s] (IPOPT only) (double, >= 0.001, read-only)
    max_cpu_time_s: 1000000.0
    # after its start, solve only once mpc/plan has this many matched subscribers (the plant, a
    # recorder; at most 10 s), so that no plan of a (re)started MPC is missing from a recording;
    # meanwhile the plant applies its safe input (integer, 0 .. 100, read-only)
    min_plan_subscribers: 0
    # wall-time limit per solve for any solver [s]; past it the step gets the fallback plan and the
    # solve finishes in the background; 0 = no limit (keep it below the plant's plan_timeout_s)
    # (double, 0 .. 3600, read-only)
    solve_time_limit_s: 2.0
