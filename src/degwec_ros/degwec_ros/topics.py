"""Topic names, message layouts and named QoS profiles shared by every DEG-WEC node.

This is ROS glue (it imports rclpy), not part of the numerical core.  Every node and tool
takes its topic names and QoS from here so the node graph is defined in one place; the
names and layouts themselves are :mod:`degwec_ros.topic_names`'s (without rclpy), which this
module exports as well.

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

from degwec_ros.topic_names import *  # noqa: F403 - the names are this module's API too
from degwec_ros.topic_names import __all__ as _NAMES

__all__ = [*_NAMES, "STREAM", "STATUS", "LATCHED", "WEIGHTS", "CLOCK", "DIAGNOSTICS"]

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
