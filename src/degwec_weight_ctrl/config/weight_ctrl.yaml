# Parameters of the weight_ctrl node (degwec-weight-ctrl --ros-args --params-file
# weight_ctrl.yaml); every value is the node's default.
# Defaults follow the public example of the paper; the paper's figures use damage_target 0.3 and
# 0.5.
# Written by tools/param_tables.py from the node's parameter table (PARAMS of
# degwec_weight_ctrl.nodes.weight_ctrl_node): change the table, then run tools/param_tables.py
# --write.
# Live parameters (eval_interval_steps, damage_target, target_time_s, c_d, activity_threshold_kV2,
# increase_every_evaluations, adaptive, budget_aim, budget_gain, budget_max_step,
# budget_window_steps, budget_sensitivity, budget_sea_exponent, budget_max_index,
# budget_min_remaining_s, status_every_steps) may be changed at run time (ros2 param set
# /weight_ctrl NAME VALUE), the others are fixed at start; an invalid value is refused with a
# reason.
/**:
  ros__parameters:
    # the plant drives /clock (bool)
    use_sim_time: true
    # namespace prefix of all DEG-WEC topics (string, read-only)
    topic_prefix: /degwec
    # number n_w of weight pairs (w1, w2) = (w_i, 1 - w_i) (integer, 2 .. 1000, read-only)
    n_weights: 15
    # smallest energy weight w1 (index 1 = most damage weight) [-] (double, 0 .. 1, 0 < w_min <
    # w_max < 1, read-only)
    w_min: 0.05
    # largest energy weight w1 (index n_weights = least damage weight) [-] (double, 0 .. 1, 0 <
    # w_min < w_max < 1, read-only)
    w_max: 0.95
    # weight index at start (1-based); the fixed index when adaptive is false (integer, 1 .. 1000,
    # 1 <= initial_index <= n_weights, read-only)
    initial_index: 6
    # N_p: MPC steps between evaluations (interval in seconds = N_p * step_s) (integer,
    # 1 .. 1000000, live)
    eval_interval_steps: 50
    # MPC step / sampling period of the costs messages [s] (double, 0.001 .. 3600, read-only)
    step_s: 0.5
    # J_d: damage budget to reach at target_time_s [-] (double, 0 .. 1e+09, > 0, live)
    damage_target: 0.35
    # t_bd: sim time at which the damage should reach damage_target [s] (double, 0 .. 1e+12, > 0,
    # live)
    target_time_s: 3000.0
    # increase band: raise the index when the prediction is below c_d * damage_target (double,
    # 0 .. 1, live)
    c_d: 0.8
    # no change when the applied input summed over the interval is below this [kV^2] (double,
    # 0 .. 1e+12, live)
    activity_threshold_kV2: 50.0
    # raise the index only at steps that are multiples of this many intervals (integer, 1 .. 1000,
    # live)
    increase_every_evaluations: 2
    # true: adapt the index; false: keep initial_index (predictions still reported); no effect
    # while fixed_w2 is set (bool, live)
    adaptive: true
    # sim time of step k = 0 [s] (double, -1e+12 .. 1e+12, read-only)
    t_start_s: 0.0
    # rule: heuristic (the paper's) or budget (spends the remaining budget over the remaining time;
    # the budget_* settings) (string, one of heuristic, budget, read-only)
    supervisor: heuristic
    # budget rule: steer to budget_aim * damage_target at target_time_s [-] (double, 0 .. 1.5, > 0,
    # live)
    budget_aim: 0.97
    # budget rule: index steps per unit of ln(allowed rate / measured rate) (double, 0 .. 100, > 0,
    # live)
    budget_gain: 1.5
    # budget rule: largest index move per evaluation (integer, 1 .. 1000, live)
    budget_max_step: 2
    # budget rule: MPC steps over which the damage rate is measured (integer, 1 .. 1000000, live)
    budget_window_steps: 2000
    # budget rule: d ln(damage rate) / d index, converts the window's damage to the current index
    # (0 = no conversion) (double, 0 .. 10, live)
    budget_sensitivity: 0.45
    # budget rule: d ln(damage rate) / d ln(Hs), converts the window's damage to the present sea
    # state of plant/costs (0 = no conversion) (double, 0 .. 20, live)
    budget_sea_exponent: 8.0
    # budget rule: highest index it moves to (the least damage weight it uses; >= n_weights: no
    # limit) (integer, 1 .. 1000, live)
    budget_max_index: 14
    # budget rule: spread the remaining budget over at least this time, so that an underspent
    # budget is not rushed at the end (0 = the true remaining time) [s] (double, 0 .. 1e+12, live)
    budget_min_remaining_s: 300.0
    # in [0, 1]: publish the fixed weights (1 - fixed_w2, fixed_w2) with index 0 instead of the
    # indexed set (the 'degwec run --w2' case; the index is then not adapted); < 0: use the weight
    # index (double, -1 .. 1, read-only)
    fixed_w2: -1.0
    # publish weight_ctrl/status at least every this many steps (and at every evaluation, change
    # and dropped message) (integer, 1 .. 1000000, live)
    status_every_steps: 20
    # step index of the run's final instant (its end state, k = n_steps): a status goes out for it
    # too, so that the last one carries the final figures; -1: none (integer, >= -1, read-only)
    final_step: -1
    # JSON file to restore the controller state from at start and to save it to after every
    # evaluation; empty: no persistence (string, read-only)
    state_file: ''
