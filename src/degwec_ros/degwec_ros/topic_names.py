"""Topic names and message layouts shared by every DEG-WEC node, without rclpy.

:mod:`degwec_ros.topics` adds the named QoS profiles (it imports rclpy) and exports all of
this; a node takes its names and QoS from there, so the node graph is defined in one
place.  What reads a recorded bag without ROS (``degwec report``) takes the names from here.

All topics live under one namespace prefix (default ``/degwec``); ``/clock`` and
``/diagnostics`` stay global.  The table of the topics with their types and QoS profiles is
:mod:`degwec_ros.topics`'s.
"""

from __future__ import annotations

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
