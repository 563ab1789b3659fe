# Parameters of the mpc node (degwec-mpc --ros-args --params-file mpc.yaml).
# Generated from the node's parameter table; every key is declared by the node.
# Read-only parameters are fixed at start; the others may be changed at run time
# (ros2 param set /mpc NAME VALUE); invalid values are refused with a reason.
/**:
  ros__parameters:
    use_sim_time: true            # the plant drives /clock
    topic_prefix: /degwec
    # ^ namespace prefix of all topics (read-only)
    horizon_s: 60.0
    # ^ prediction horizon N * step [s] (read-only)
    step_s: 0.5
    # ^ OCP step = sampling period [s] (read-only)
    t0: 0.0
    # ^ sim time of step 0 [s] (read-only)
    params_file: ''
    # ^ model parameter YAML (empty = packaged parameters) (read-only)
    wait_for_weights: true
    # ^ solve only once the weights stamped t_k arrived (lockstep with the supervisor); false: use the latest weights
    weights_timeout_s: 2.0
    # ^ lockstep: wall time to wait for the weights of t_k once state and forecast are there; then solve with the last weights and stop waiting until the supervisor is heard again [s]
    default_w2: 0.4
    # ^ damage weight used until the first weights message
    max_iter: 3000
    # ^ IPOPT iteration limit per solve (read-only)
    max_cpu_time_s: 1000000.0
    # ^ IPOPT's own CPU-time limit per solve [s] (read-only)
    min_plan_subscribers: 0
    # ^ after its start, solve only once mpc/plan has this many matched subscribers (the plant, a recorder; at most 10 s), so that no plan of a (re)started MPC is missing from a recording; meanwhile the plant applies its safe input (read-only)
    solve_time_limit_s: 2.0
    # ^ wall-time limit per solve for any solver [s]; past it the step gets the fallback plan and the solve finishes in the background; 0 = no limit (keep it below the plant's plan_timeout_s) (read-only)
