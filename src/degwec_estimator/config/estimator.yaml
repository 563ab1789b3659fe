# Parameters of the estimator node (degwec-estimator --ros-args --params-file estimator.yaml);
# every value is the node's default.
# degwec run and the launch file start it with --estimator kf (estimator:=kf) and set the sensor
# parameters from the scenario, as for the plant.
# Written by tools/param_tables.py from the node's parameter table (PARAMS of
# degwec_estimator.nodes.estimator_node): change the table, then run tools/param_tables.py --write.
# Live parameters (status_every) may be changed at run time (ros2 param set /estimator NAME VALUE),
# the others are fixed at start; an invalid value is refused with a reason.
/**:
  ros__parameters:
    # it works on the stamps of the measurements, not on a clock (bool)
    use_sim_time: false
    # namespace prefix of all topics (string, read-only)
    topic_prefix: /degwec
    # MPC step = sampling period [s] (double, 0.001 .. 60, read-only)
    step_s: 0.5
    # sim time of step 0 [s] (double, read-only)
    t0: 0.0
    # model parameter YAML of the controller's model (empty = packaged parameters) (string,
    # read-only)
    params_file: ''
    # excitation model of the filter: ho (bank of resonators) or rw (random walk) (string, one of
    # rw, ho, read-only)
    model: ho
    # ho: number of resonators (integer, 1 .. 64, read-only)
    resonators: 16
    # ho: relative damping of each resonator [-] (double, >= 1e-09, read-only)
    damping: 0.02
    # ho: lowest resonator frequency [rad/s] (double, >= 1e-09, read-only)
    omega_low_rad_s: 0.25
    # ho: highest resonator frequency [rad/s] (above omega_low_rad_s) (double, >= 1e-09, read-only)
    omega_high_rad_s: 2.2
    # ho: significant wave height of the design sea state [m] (double, >= 1e-09, read-only)
    design_Hs_m: 0.34848547349522574
    # ho: peak period of the design sea state [s] (double, >= 1e-09, read-only)
    design_Tp_s: 11.659964250894394
    # rw: intensity of the random walk [1e5 N m / sqrt(s)] (double, >= 1e-12, read-only)
    rw_sigma: 1.0
    # intensity of an unmodelled torque on the flap [(1e5 N m)^2 s] (double, >= 0, read-only)
    flap_noise: 0.0001
    # window of the innovation test [s] (double, >= 1e-06, read-only)
    divergence_window_s: 10.0
    # mean NIS per measured value over the window above which the filter has diverged and is
    # started again (double, >= 1e-09, read-only)
    divergence_nis: 25.0
    # after a start or restart the estimate is not valid for this long [s] (double, >= 0,
    # read-only)
    settle_s: 5.0
    # sampling rate of the sensors [Hz] (a whole number of samples per step) (double,
    # 0.001 .. 100000, read-only)
    sensor_rate_hz: 20.0
    # standard deviation of the angle sensor's noise [deg] (the filter's measurement noise)
    # (double, >= 0, read-only)
    angle_noise_deg: 0.01
    # standard deviation of the velocity sensor's noise [deg/s]; negative = no velocity sensor
    # (double, read-only)
    velocity_noise_deg_s: 0.05
    # publish estimator/status every this many periods (integer, >= 1, live)
    status_every: 20
    # step index of the run's final instant (its end state, k = n_steps): a status goes out for it
    # too, so that the last one carries the final figures; -1: none (integer, >= -1, read-only)
    final_step: -1
    # process measurements only once estimator/state has this many matched subscribers (the MPC, a
    # wave node with the ar forecast, a monitor, a recorder; at most 10 s after the start): an
    # estimate sent before discovery has matched a reader is lost for it (integer, 0 .. 100,
    # read-only)
    min_state_subscribers: 0
