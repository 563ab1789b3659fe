# Parameters of the replay node (degwec-replay --ros-args --params-file replay.yaml); every value
# is the node's default.
# bag_path is required: give it with -p bag_path:=DIR.
# Written by tools/param_tables.py from the node's parameter table (PARAMS of
# degwec_bag.nodes.replay_node): change the table, then run tools/param_tables.py --write.
# Every parameter is fixed at start; an invalid value is refused with a reason.
/**:
  ros__parameters:
    # the timing is wall time; clock_hz publishes /clock from the bag (bool)
    use_sim_time: false
    # bag directory to replay (required) (string, read-only)
    bag_path: ''
    # playback rate factor (2.0 = twice as fast) [-] (double, 0.001 .. 1e+06, read-only)
    rate: 1.0
    # start again at the end (each pass lasts the bag's time span) (bool, read-only)
    loop: false
    # topics to replay (unset: all, subject to topic_regex) (string[], unset by default, read-only)
    # topics: []
    # regular expression of topics to replay (string, read-only)
    topic_regex: ''
    # regular expression of topics to skip (string, read-only)
    exclude_regex: ''
    # skip this much of the bag's beginning [s of bag time] (double, 0 .. 1e+09, read-only)
    start_offset_s: 0.0
    # publish /clock from the bag timeline at this wall rate [Hz] (0: off; a recorded /clock is
    # then not replayed) (double, 0 .. 10000, read-only)
    clock_hz: 0.0
    # YAML file of per-topic QoS overrides (rosbag2's --qos-profile-overrides-path format; empty:
    # none) (string, read-only)
    qos_overrides_path: ''
    # history depth of volatile publishers (transient_local ones keep the last message) (integer,
    # 1 .. 100000, read-only)
    qos_depth: 1000
    # wait up to this long for a subscriber on every topic before starting [s] (0: no wait)
    # (double, 0 .. 1e+09, read-only)
    wait_for_subscribers_s: 0.0
    # print progress to stderr (bool, read-only)
    progress: false
    # start playing when constructed (false: call start()) (bool, read-only)
    autostart: true
