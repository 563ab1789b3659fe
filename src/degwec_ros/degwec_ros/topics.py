"""Topic names, message layouts and named QoS profiles shared by every DEG-WEC node.

This is ROS glue (it imports rclpy), not part of the numerical core.  Every node and tool
takes its topic names and QoS from here so the node graph is defined in one place.

All topics live under one namespace prefix (default ``/degwec``); ``/clock`` stays global
because rclpy's time source subscribes to exactly that name.

=============================  ===============================  =======================
topic (relative to prefix)     type                             QoS profile
=============================  ===============================  =======================
``wave/excitation``            geometry_msgs/WrenchStamped      ``STREAM``
``wave/forecast``              trajectory_msgs/JointTrajectory  ``STREAM``
``wave/status``                diagnostic_msgs/DiagnosticArray  ``STATUS``
``plant/joint_states``         sensor_msgs/JointState           ``STREAM``
``plant/state``                sensor_msgs/JointState           ``STREAM``
``plant/costs``                sensor_msgs/JointState           ``STREAM``
``plant/status``               diagnostic_msgs/DiagnosticArray  ``STATUS``
``mpc/plan``                   trajectory_msgs/JointTrajectory  ``STREAM``
``mpc/prediction``             trajectory_msgs/JointTrajectory  ``STREAM``
``mpc/status``                 diagnostic_msgs/DiagnosticArray  ``STATUS``
``weight_ctrl/weights``        sensor_msgs/JointState           ``LATCHED``
``weight_ctrl/index``          std_msgs/Int32                   ``LATCHED``
``weight_ctrl/status``         diagnostic_msgs/DiagnosticArray  ``STATUS``
``plant/measurements``         trajectory_msgs/JointTrajectory  ``STREAM``
``estimator/state``            sensor_msgs/JointState           ``STREAM``
``estimator/excitation``       trajectory_msgs/JointTrajectory  ``STREAM``
``estimator/status``           diagnostic_msgs/DiagnosticArray  ``STATUS``
``/clock``                     rosgraph_msgs/Clock              ``CLOCK``
``/diagnostics``               diagnostic_msgs/DiagnosticArray  ``DIAGNOSTICS``
=============================  ===============================  =======================

``/diagnostics`` is global like ``/clock``: it is where ROS tools (diagnostic_aggregator,
rqt_robot_monitor, ``ros2 topic echo /diagnostics``) look for node health.  Every node
publishes its status there once per :data:`DIAGNOSTICS_PERIOD_S` of wall time (see
:mod:`degwec_ros.diagnostics`); the per-step status topics stay as they are.
"""

from __future__ import annotations

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

__all__ = [
    "DEFAULT_NAMESPACE",
    "TOPIC_EXCITATION",
    "TOPIC_FORECAST",
    "TOPIC_WAVE_STATUS",
    "TOPIC_JOINT_STATES",
    "TOPIC_STATE",
    "TOPIC_COSTS",
    "TOPIC_PLANT_STATUS",
    "TOPIC_PLAN",
    "TOPIC_PREDICTION",
    "TOPIC_MPC_STATUS",
    "TOPIC_WEIGHTS",
    "TOPIC_WEIGHT_INDEX",
    "TOPIC_WEIGHT_STATUS",
    "TOPIC_MEASUREMENTS",
    "TOPIC_ESTIMATE",
    "TOPIC_ESTIMATED_EXCITATION",
    "TOPIC_ESTIMATOR_STATUS",
    "TOPIC_CLOCK",
    "TOPIC_DIAGNOSTICS",
    "STATE_JOINT_NAMES",
    "COST_JOINT_NAMES",
    "WEIGHT_JOINT_NAMES",
    "FLAP_JOINT",
    "INPUT_JOINT",
    "EXCITATION_JOINT",
    "PREDICTION_JOINT_NAMES",
    "MEASUREMENT_JOINT_NAMES",
    "ESTIMATE_JOINT_NAMES",
    "ESTIMATED_EXCITATION_JOINT_NAMES",
    "STREAM",
    "STATUS",
    "LATCHED",
    "WEIGHTS",
    "CLOCK",
    "DIAGNOSTICS",
    "DIAGNOSTICS_PERIOD_S",
    "STALE_AFTER_S",
    "topic",
]

DEFAULT_NAMESPACE = "/degwec"

TOPIC_EXCITATION = "wave/excitation"
TOPIC_WAVE_STATUS = "wave/status"
TOPIC_FORECAST = "wave/forecast"
TOPIC_JOINT_STATES = "plant/joint_states"
TOPIC_STATE = "plant/state"
TOPIC_COSTS = "plant/costs"
TOPIC_PLANT_STATUS = "plant/status"
TOPIC_PLAN = "mpc/plan"
TOPIC_PREDICTION = "mpc/prediction"
TOPIC_MPC_STATUS = "mpc/status"
TOPIC_WEIGHTS = "weight_ctrl/weights"
TOPIC_WEIGHT_INDEX = "weight_ctrl/index"
TOPIC_WEIGHT_STATUS = "weight_ctrl/status"
TOPIC_MEASUREMENTS = "plant/measurements"
TOPIC_ESTIMATE = "estimator/state"
TOPIC_ESTIMATED_EXCITATION = "estimator/excitation"
TOPIC_ESTIMATOR_STATUS = "estimator/status"
TOPIC_CLOCK = "/clock"
TOPIC_DIAGNOSTICS = "/diagnostics"

#: ``plant/state``: JointState.position holds the model state in this order
#: (theta [rad], delta [rad/s], radiation states z1..z3 [model units]) followed by the input
#: u being applied at the stamp [kV^2] (with first-order hold the input is part of the state:
#: it is u[0] of the next MPC problem).
STATE_JOINT_NAMES = ("theta", "delta", "z1", "z2", "z3", "u")
#: ``plant/costs``: JointState.position holds the accumulated costs and the input applied
#: over the last period: J1 [MJ] (integral term), J1 with storage [MJ], J2 [-],
#: u at the end of the last period [kV^2], sum of applied u samples [kV^2], and the
#: significant wave height of the sea state at the stamp [m] (0 = not known, e.g. a recorded
#: sea; the budget supervisor's sea-state input).
COST_JOINT_NAMES = ("J1_MJ", "J1_with_storage_MJ", "J2", "u_applied_kV2", "u_applied_sum_kV2",
                    "sea_Hs_m")
#: ``weight_ctrl/weights``: JointState.position = [w1, w2] (energy weight, damage weight).
WEIGHT_JOINT_NAMES = ("w1", "w2")
#: ``plant/joint_states``: the flap hinge (position theta [rad], velocity delta [rad/s],
#: effort = PTO torque -C0 theta v^2 [N m]).
FLAP_JOINT = "flap_hinge"
#: ``mpc/plan``: JointTrajectory with one joint, positions = [u_k] [kV^2].
INPUT_JOINT = "deg_input_u"
#: ``wave/forecast``: JointTrajectory with one joint, effort = [d_k] [N m].
EXCITATION_JOINT = "wave_excitation"
#: ``mpc/prediction``: JointTrajectory positions = predicted extended state per sample.
PREDICTION_JOINT_NAMES = ("theta", "delta", "z1", "z2", "z3", "J1_MJ", "J2")
#: ``plant/measurements``: one JointTrajectory per sampling period (and one for the sample
#: at the start), stamped with the period's start t_k (t0 for the first); one point per
#: sample that was not lost, ``time_from_start`` = sample time - stamp, positions =
#: [measured theta [rad], measured delta [rad/s] (NaN: no velocity sensor), applied u
#: [kV^2]].
MEASUREMENT_JOINT_NAMES = ("theta", "delta", "u")
#: ``estimator/state``: JointState stamped t_k, position = the estimate (theta [rad],
#: delta [rad/s], z1..z3, the applied u [kV^2] from the measurements, the excitation d
#: [N m], valid 1.0 / 0.0), effort = their standard deviations (0 for u and valid).  The
#: first six values have the layout of ``plant/state``.
ESTIMATE_JOINT_NAMES = ("theta", "delta", "z1", "z2", "z3", "u", "d", "valid")
#: ``estimator/excitation``: JointTrajectory per period, stamped t_k, one point per sensor
#: sample of the period (``time_from_start`` = sample time - t_k), positions = [d estimate,
#: its standard deviation] [N m].
ESTIMATED_EXCITATION_JOINT_NAMES = ("d", "d_std")

# Named QoS profiles.  Depths are sized for lockstep operation at up to a few hundred
# messages per second; nothing here relies on history beyond the latest few samples.
STREAM = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=20,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
"""Every per-step stream: what the control loop depends on (state, costs, forecast, plan)
and what only informs (joint states, excitation, prediction).  Reliable, so that a lockstep
loop loses nothing and a recording of it is complete (a monitoring subscriber may still ask
for best effort); volatile, because a sample is only worth its instant (a late joiner waits
for the next one, and a restarted reader gets the pending instant republished by the node
that serves it)."""

STATUS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=20,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""diagnostic_msgs status of each node: reliable, transient local, keep last 20.

Transient local because a status says how the node stands, and a reader that matches late
must not miss what was published before: discovery is not symmetric, so a reader may
already see the publisher while the publisher has not matched the reader yet, and a
volatile status sent in that gap is lost for it.  With this profile the writer hands its
last 20 statuses to every reader that asks for transient local when they match (a run
monitor, a recorder, ``ros2 topic echo``); a volatile reader still matches and gets the
new ones.  The wave node, the MPC and the supervisor publish a status when they start, so a
reader knows that the match is made once that one has arrived (``degwec run`` waits for it
before the plant's first step; the plant waits for its own status readers).  The history
costs nothing per message: a reliable writer holds up to the same 20 samples anyway."""

LATCHED = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""Configuration-like values (the weight index, the recorder's status): transient local
with depth 1, so that a late joiner gets the current value and only that."""

WEIGHTS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1000,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""``weight_ctrl/weights``: reliable, transient local, keep last 1000 (as ``/rosout``).
Each message holds the weights of one instant (its stamp), and the supervisor publishes up
to two per step (those of k and, when they cannot change, those of k + 1 ahead).  A late
joiner (a recorder, the MPC) gets the current weights, and a restarted supervisor's first
messages reach the readers that match it after they were sent.  The depth bounds how late
that match may come: discovery of a restarted process can take seconds on a loaded host.
1000 messages are 500 steps (25 s of a run at 10x real time); the writer keeps them
whatever the readers ask for, about 0.1 MB.  The MPC keeps the newest stamp and ignores
older ones."""

CLOCK = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
"""``/clock``: only the latest time matters, hence depth 1 (rclpy's TimeSource subscribes
best effort with depth 1); reliable, so that it serves both that reader and a reliable
recorder."""

DIAGNOSTICS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
"""``/diagnostics``: the system default QoS (reliable, volatile, keep last 10), as
diagnostic_updater publishes it and as diagnostic_aggregator subscribes; a report a second
needs no deeper history than that."""

#: Period of the ``/diagnostics`` reports [s of wall time]: diagnostic_updater's default
#: period, and the rate at which diagnostic_aggregator republishes.
DIAGNOSTICS_PERIOD_S = 1.0
#: A node whose input has not advanced for this long [s of wall time] reports STALE on
#: ``/diagnostics`` (the timeout after which diagnostic_aggregator marks an item stale).
STALE_AFTER_S = 5.0


def topic(namespace: str, name: str) -> str:
    """Absolute topic name of ``name`` under ``namespace`` (``/clock`` stays global).

    >>> topic("/degwec", "plant/state")
    '/degwec/plant/state'
    """
    if name.startswith("/"):
        return name
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    return f"{ns}/{name}"
