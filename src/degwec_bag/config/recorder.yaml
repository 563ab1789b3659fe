# Parameters of the recorder node (degwec-recorder --ros-args --params-file recorder.yaml); every
# value is the node's default.
# degwec record and degwec run set these parameters themselves.
# Written by tools/param_tables.py from the node's parameter table (PARAMS of
# degwec_bag.nodes.recorder_node): change the table, then run tools/param_tables.py --write.
# Every parameter is fixed at start; an invalid value is refused with a reason.
/**:
  ros__parameters:
    # true: log times on /clock (the sim time of a run); false: the system clock (bool)
    use_sim_time: false
    # bag directory to create (default degwec_<date-time> in the working directory) (string,
    # read-only)
    bag_path: ''
    # prefix of the topics recorded by default (string, read-only)
    namespace: /degwec
    # explicit list of absolute topic names (unset: the whole namespace) (string[], unset by
    # default, read-only)
    # topics: []
    # regular expression of topic names to record (in addition to topics) (string, read-only)
    topic_regex: ''
    # regular expression of topic names never to record (string, read-only)
    exclude_regex: ''
    # also record /clock when recording the whole namespace (bool, read-only)
    include_clock: true
    # topics that must be subscribed before the status reports ready (string[], unset by default,
    # read-only)
    # expected_topics: []
    # graph polling period for late topics [s] (double, 0.01 .. 60, read-only)
    discovery_period_s: 0.25
    # chunk compression (string, one of none, zstd, lz4, read-only)
    compression: zstd
    # chunk size [bytes] (integer, 1024 .. 1073741824, read-only)
    chunk_size: 262144
    # write a chunk at the latest this long after its first message [s] (0: size only) (double,
    # 0 .. 3600, read-only)
    flush_interval_s: 1.0
    # split into a new file at this size [bytes] (0: never) (integer, >= 0, read-only)
    max_bag_size: 0
    # split into a new file after this much recorded time [s] (0: never) (double, 0 .. 1e+09,
    # read-only)
    max_bag_duration_s: 0.0
    # subscription history depth (integer, 1 .. 100000, read-only)
    qos_depth: 1000
    # fsync each written chunk (bool, read-only)
    fsync: false
    # period at which queued messages are taken and written [s, steady clock] (double, 0.0005 .. 1,
    # read-only)
    poll_period_s: 0.02
