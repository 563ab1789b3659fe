# Parameters of the weight_ctrl node (degwec-weight-ctrl --ros-args --params-file weight_ctrl.yaml).
# Defaults follow the public example of the paper; the paper's figures use damage_target 0.3
# and 0.5.  Read-only parameters (fixed at start): topic_prefix, n_weights, w_min, w_max,
# initial_index, step_s, t_start_s, fixed_w2, state_file.  The others may be changed at run time
# (ros2 param set /weight_ctrl damage_target 0.5); invalid values are refused with a reason.
/**:
  ros__parameters:
    use_sim_time: true            # the plant drives /clock
    topic_prefix: /degwec
    # weight set: w1 = linspace(w_min, w_max, n_weights), (w1, w2) = (w_i, 1 - w_i);
    # a lower index means more weight on damage
    n_weights: 15
    w_min: 0.05
    w_max: 0.95
    initial_index: 6              # also the fixed index when adaptive is false
    adaptive: true
    fixed_w2: -1.0                # in [0, 1]: fixed weights (1 - fixed_w2, fixed_w2), index 0
    # evaluation every eval_interval_steps MPC steps: 50 * 0.5 s = 25 s
    eval_interval_steps: 50
    step_s: 0.5                   # [s] must equal the MPC/plant step
    t_start_s: 0.0                # [s] sim time of step 0
    damage_target: 0.35           # J_d [-]
    target_time_s: 3000.0         # t_bd [s]
    c_d: 0.8                      # raise the index below c_d * J_d ...
    increase_every_evaluations: 2 # ... only at every second evaluation
    activity_threshold_kV2: 50.0  # [kV^2] summed applied input per interval; below: no change
    status_every_steps: 20        # status at least this often (and at evaluations/changes)
    state_file: ""                # JSON state to restore from / save to; empty: none
