"""``degwec-recorder``: record the system's topics into a rosbag2-compatible MCAP bag.

The node subscribes with raw (serialized) subscriptions to every topic under the namespace
(plus ``/clock``) or to an explicit list / regular expression, finds late topics by polling
the ROS graph, and hands each message's bytes with its receive time on the node's clock (sim
time with ``use_sim_time``) to :class:`~degwec_bag.BagWriter`: no decoding on the
hot path.  For throughput the executor never waits on the recording subscriptions (one
executor wake-up costs more than writing a message); a steady timer (``poll_period_s``)
takes every queued message of every subscription, sorts them by the middleware's reception
time stamp and writes them.  With sim time a message's log time is the latest ``/clock``
received before it.

QoS follows rosbag2: the subscription is reliable only if every publisher offers reliable and
transient_local only if every publisher offers transient_local; the offered profiles are
stored in the bag so a player can offer them again.

Status: ``<namespace>/recorder/status`` (diagnostic_msgs/DiagnosticArray, latched) says which
topics are recorded, how many messages were written, whether every topic of the
``expected_topics`` parameter is subscribed (key ``ready``), and any write error.  The node
also logs ``recording N topics: ...`` each time the set grows.

Stopping: SIGINT/SIGTERM close the bag cleanly (summary, index, ``metadata.yaml``).  The
process handles both signals itself (:class:`StopRequest`, rclpy's handlers are not
installed): a signal only asks the spin loop to stop; then, with the ROS context still valid
and no middleware call racing with it, the recorder takes what is still queued, closes the
bag and syncs it to disk, and only after that destroys its subscriptions and shuts the
context down, so nothing that fails in the middleware's teardown can touch the recording.  A
second signal while the bag is being closed changes nothing.  After SIGKILL (or a crash
before the close), ``degwec bag repair BAG`` recovers everything up to the last written
chunk.  A write error (disk full, unwritable path) stops recording, is logged and published
on the status topic, and makes the process exit with status 1; it never touches other
processes.

Example::

    degwec-recorder --ros-args -p bag_path:=runs/run1 -p namespace:=/degwec \\
        -p use_sim_time:=true -p expected_topics:="['/degwec/plant/state']"
"""

from __future__ import annotations

import datetime
import functools
import re
import signal
import struct
import sys
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.task import Future

from degwec_bag import (
    COMPRESSIONS,
    DEFAULT_CHUNK_SIZE,
    DEFAULT_COMPRESSION,
    BagError,
    BagWriter,
)
from degwec_bag.qos import adapt_request_to_offers
from degwec_bag.ros_glue import (
    message_class,
    offered_profiles,
    profile_to_rclpy,
    select_topics,
)
from degwec_bag.schema import SchemaError
from degwec_ros import topics as itf
from degwec_ros.diagnostics import NO_HARDWARE, NodeDiagnostics
from degwec_ros.node_main import Lifecycle, StopRequest, run_node, spin_node
from degwec_ros.params import ParamSpec, check_change, declare_all
from degwec_ros.params import values as parameter_values
from degwec_ros.polling import PolledGroup, never_called, take_all

__all__ = ["STATUS_TOPIC", "PARAMS", "RecorderNode", "default_bag_name", "main",
           "record"]

#: The recorder's parameters (all fixed at start-up).
PARAMS = (
    ParamSpec("bag_path", "", "bag directory to create (default degwec_<date-time> in the "
              "working directory)", read_only=True),
    ParamSpec("namespace", itf.DEFAULT_NAMESPACE,
              "prefix of the topics recorded by default", read_only=True),
    ParamSpec("topics", Parameter.Type.STRING_ARRAY,
              "explicit list of absolute topic names (unset: the whole namespace)",
              read_only=True),
    ParamSpec("topic_regex", "", "regular expression of topic names to record (in addition "
              "to topics)", read_only=True),
    ParamSpec("exclude_regex", "", "regular expression of topic names never to record",
              read_only=True),
    ParamSpec("include_clock", True, "also record /clock when recording the whole namespace",
              read_only=True),
    ParamSpec("expected_topics", Parameter.Type.STRING_ARRAY,
              "topics that must be subscribed before the status reports ready",
              read_only=True),
    ParamSpec("discovery_period_s", 0.25, "graph polling period for late topics [s]",
              low=0.01, high=60.0, read_only=True),
    ParamSpec("compression", DEFAULT_COMPRESSION, "chunk compression", choices=COMPRESSIONS,
              read_only=True),
    ParamSpec("chunk_size", DEFAULT_CHUNK_SIZE, "chunk size [bytes]", low=1024, high=1 << 30,
              read_only=True),
    ParamSpec("flush_interval_s", 1.0, "write a chunk at the latest this long after its "
              "first message [s] (0: size only)", low=0.0, high=3600.0, read_only=True),
    ParamSpec("max_bag_size", 0, "split into a new file at this size [bytes] (0: never)",
              low=0, read_only=True),
    ParamSpec("max_bag_duration_s", 0.0, "split into a new file after this much recorded "
              "time [s] (0: never)", low=0.0, high=1e9, read_only=True),
    ParamSpec("qos_depth", 1000, "subscription history depth", low=1, high=100000,
              read_only=True),
    ParamSpec("fsync", False, "fsync each written chunk", read_only=True),
    ParamSpec("poll_period_s", 0.02, "period at which queued messages are taken and written "
              "[s, steady clock]", low=0.0005, high=1.0, read_only=True),
)


def _reception_time(item: tuple[int, int, bytes]) -> int:
    return item[0]


def _clock_ns(data: bytes, default: int) -> int:
    """Time in a serialized rosgraph_msgs/Clock [ns] (``default`` if malformed)."""
    if len(data) < 12:
        return default
    sec, nanosec = struct.unpack("<iI" if data[1] else ">iI", data[4:12])
    return sec * 1_000_000_000 + nanosec
#: Status topic, relative to the namespace.
STATUS_TOPIC = "recorder/status"


def default_bag_name(now: datetime.datetime | None = None) -> str:
    """rosbag2-style default bag directory name ``degwec_YYYY_MM_DD-HH_MM_SS``."""
    now = now or datetime.datetime.now()
    return now.strftime("degwec_%Y_%m_%d-%H_%M_%S")


class RecorderNode(Node):
    """Record topics into a bag directory; see the module docstring.

    Parameters: :data:`PARAMS` (ROS parameters, all read-only at run time; ``--help`` of
    ``degwec-recorder`` lists them).
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("degwec_recorder", **kwargs)
        self._specs = declare_all(self, PARAMS)
        p = parameter_values(self, self._specs)
        # (all read-only: rclpy refuses a live change before this check is reached)
        self.add_on_set_parameters_callback(lambda params: check_change(self._specs, params))
        for name in ("topics", "expected_topics"):
            p[name] = list(p[name] or [])  # an unset string array reads as None
        self._check(p)
        self.namespace_prefix = "/" + str(p["namespace"]).strip("/")
        self.status_topic = itf.topic(self.namespace_prefix, STATUS_TOPIC)
        self._topics = list(p["topics"])
        self._regex = str(p["topic_regex"])
        self._exclude = str(p["exclude_regex"])
        self._include_clock = bool(p["include_clock"])
        self._expected = [str(t) for t in p["expected_topics"]]
        self._depth = int(p["qos_depth"])
        bag_path = str(p["bag_path"]) or default_bag_name()
        #: Completed with the process exit status when recording stops by itself.
        self.done = Future()
        self.error: str = ""
        self._subscriptions_by_topic: dict[str, Any] = {}
        self._takers: list[tuple[Any, int]] = []
        self._manual_group = PolledGroup()
        self._clock_channel: int | None = None
        # /clock as this node sees it (a run in a namespace remaps it into that)
        self._clock_topic = self.resolve_topic_name(itf.TOPIC_CLOCK)
        self._sim_time_ns: int | None = None
        self._types: dict[str, str] = {}
        self._warned_types: set[str] = set()
        use_sim_time = bool(self.get_parameter("use_sim_time").value)
        self._use_sim_time = use_sim_time
        self.writer: BagWriter | None = BagWriter(
            bag_path, chunk_size=int(p["chunk_size"]), compression=str(p["compression"]),
            flush_interval_s=float(p["flush_interval_s"]), max_file_size=int(p["max_bag_size"]),
            max_file_duration_ns=int(float(p["max_bag_duration_s"]) * 1e9),
            fsync=bool(p["fsync"]),
            custom_data={"recorder": "degwec_bag.nodes.recorder_node",
                         "namespace": self.namespace_prefix,
                         "use_sim_time": str(use_sim_time).lower()})
        self.bag_path = self.writer.path
        self._status_pub = self.create_publisher(DiagnosticArray, self.status_topic,
                                                 itf.LATCHED)
        # Graph polling and chunk flushing run on the steady clock: with use_sim_time they
        # must keep working while sim time stands still (before the first /clock, or when
        # the plant waits).
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._discovery_timer = self.create_timer(float(p["discovery_period_s"]),
                                                  self._discover, clock=steady)
        self._flush_timer = self.create_timer(
            max(0.05, float(p["flush_interval_s"]) / 2.0) if p["flush_interval_s"] else 1.0,
            self._flush, clock=steady)
        self._status_timer = self.create_timer(1.0, self._publish_status, clock=steady)
        self._drain_timer = self.create_timer(float(p["poll_period_s"]), self._drain,
                                              clock=steady)
        self._diagnostics = NodeDiagnostics(self, "recording", NO_HARDWARE,
                                            self._diagnostic_report)
        self.get_logger().info(f"recording into {self.bag_path}")
        self._discover()

    # -- parameters ---------------------------------------------------------------------
    @staticmethod
    def _check(p: dict[str, Any]) -> None:
        """Refuse bad values at start-up with a reason (:func:`declare_all` checks ranges and
        choices)."""
        for key in ("topic_regex", "exclude_regex"):
            try:
                re.compile(p[key])
            except re.error as exc:
                raise ValueError(f"parameter {key}={p[key]!r} is not a regular expression: "
                                 f"{exc}") from None
        for key in ("topics", "expected_topics"):
            bad = [t for t in p[key] if not str(t).startswith("/")]
            if bad:
                raise ValueError(f"parameter {key}: topic names must be absolute, got {bad}")

    # -- discovery ----------------------------------------------------------------------
    def _discover(self) -> None:
        if self.writer is None:
            return
        wanted = select_topics(
            self.get_topic_names_and_types(), self.namespace_prefix, self._topics,
            self._regex, self._exclude, self._include_clock,
            always_exclude=(self.status_topic,))
        added = []
        for name, type_name in sorted(wanted.items()):
            # Like rosbag2: subscribe once a publisher exists, so that the QoS it offers is
            # known (a topic seen only through subscribers, e.g. /clock of sim-time nodes,
            # waits for its publisher).
            if name in self._subscriptions_by_topic or self.count_publishers(name) == 0:
                continue
            if self._subscribe(name, type_name):
                added.append(name)
        if added:
            self.get_logger().info(
                f"recording {len(self._subscriptions_by_topic)} topics: "
                f"{', '.join(sorted(self._subscriptions_by_topic))}")
            if self._expected and self.ready:
                self.get_logger().info(f"all {len(self._expected)} expected topics subscribed")
            self._publish_status()

    def _subscribe(self, name: str, type_name: str) -> bool:
        try:
            msg_type = message_class(type_name)
            offers = offered_profiles(self, name)
            channel_id = self.writer.add_topic(name, type_name, offers)
        except (SchemaError, BagError) as exc:
            if name not in self._warned_types:
                self._warned_types.add(name)
                self.get_logger().warning(f"not recording {name} ({type_name}): {exc}")
            if isinstance(exc, BagError) and self.writer.failed is not None:
                self._stop_on_error(exc)
            return False
        qos = profile_to_rclpy(adapt_request_to_offers(offers, self._depth))
        subscription = self.create_subscription(
            msg_type, name, never_called, qos, raw=True,
            callback_group=self._manual_group)
        self._subscriptions_by_topic[name] = subscription
        self._takers.append((subscription, channel_id))
        if name == self._clock_topic:
            self._clock_channel = channel_id
        self._types[name] = type_name
        return True

    def _drain(self) -> None:
        """Take every queued message of every subscription, in reception order, and write it.

        Log time: without sim time the middleware's reception time stamp (system clock, the
        node's ROS time); with sim time the latest /clock value received before the message
        (exact when /clock is recorded, else the node's clock at this drain).
        """
        if self.writer is None:
            return
        batch: list[tuple[int, int, bytes]] = []
        for subscription, channel_id in self._takers:
            batch.extend((info["received_timestamp"], channel_id, data)
                         for data, info in take_all(subscription, raw=True))
        if not batch:
            return
        batch.sort(key=_reception_time)
        write = self.writer.write_channel
        try:
            if not self._use_sim_time:
                for received, channel_id, data in batch:
                    write(channel_id, data, received)
                return
            if self._clock_channel is None or self._sim_time_ns is None:
                self._sim_time_ns = self.get_clock().now().nanoseconds
            sim = self._sim_time_ns
            clock_channel = self._clock_channel
            for _, channel_id, data in batch:
                if channel_id == clock_channel:
                    sim = max(sim, _clock_ns(data, sim))
                write(channel_id, data, sim)
            self._sim_time_ns = sim
        except BagError as exc:
            self._stop_on_error(exc)

    @property
    def ready(self) -> bool:
        """True when every expected topic is subscribed."""
        return all(t in self._subscriptions_by_topic for t in self._expected)

    @property
    def recorded_topics(self) -> list[str]:
        """Topics currently subscribed."""
        return sorted(self._subscriptions_by_topic)

    # -- housekeeping -------------------------------------------------------------------
    def _flush(self) -> None:
        if self.writer is None:
            return
        try:
            self.writer.flush_due()
        except BagError as exc:
            self._stop_on_error(exc)

    def _status(self) -> DiagnosticStatus:
        missing = [t for t in self._expected if t not in self._subscriptions_by_topic]
        level = DiagnosticStatus.ERROR if self.error else (
            DiagnosticStatus.OK if not missing else DiagnosticStatus.WARN)
        if self.error:
            message = f"recording stopped: {self.error}"
        elif missing:
            message = f"waiting for {len(missing)} expected topics"
        else:
            message = f"recording {len(self._subscriptions_by_topic)} topics"
        count = self.writer.message_count if self.writer is not None else 0
        persisted = self.writer.persisted_message_count if self.writer is not None else 0
        values = {
            "bag_path": str(self.bag_path), "ready": str(self.ready and not self.error).lower(),
            "recording": str(self.writer is not None).lower(),
            "topic_count": str(len(self._subscriptions_by_topic)),
            "topics": ",".join(self.recorded_topics), "missing": ",".join(missing),
            "message_count": str(count), "persisted_message_count": str(persisted),
            "error": self.error}
        return DiagnosticStatus(level=level, name=self._diagnostics.name,
                                message=message, hardware_id=self._diagnostics.hardware_id,
                                values=[KeyValue(key=k, value=v) for k, v in values.items()])

    def _diagnostic_report(self):
        status = self._status()
        return status.level, status.message, {kv.key: kv.value for kv in status.values}

    def _publish_status(self) -> None:
        msg = DiagnosticArray(status=[self._status()])
        msg.header.stamp = self.get_clock().now().to_msg()
        try:
            self._status_pub.publish(msg)
        except Exception:  # noqa: BLE001 - the context may be shutting down
            pass

    def _stop_on_error(self, exc: BaseException) -> None:
        if self.error:
            return
        self.error = str(exc)
        self.get_logger().error(f"recording stopped: {exc}")
        writer, self.writer = self.writer, None
        if writer is not None:
            try:
                writer.close()
            except BagError:
                pass
        for subscription in self._subscriptions_by_topic.values():
            self.destroy_subscription(subscription)
        self._subscriptions_by_topic.clear()
        self._takers.clear()
        self._publish_status()
        if not self.done.done():
            self.done.set_result(1)

    # -- shutdown -----------------------------------------------------------------------
    def close_bag(self) -> None:
        """Stop recording and close the bag (summary, index, metadata.yaml, synced to disk);
        idempotent.

        Order: what is still queued is taken and written, the bag is closed, and only then
        are the subscriptions destroyed (a middleware fault while they are torn down cannot
        reach a closed bag).
        """
        if self.writer is None:
            return
        try:
            self._drain()  # what arrived since the last poll
        except Exception as exc:  # noqa: BLE001 - keep what was written: close regardless
            self._say(f"could not take the last queued messages: {exc}", error=True)
        writer, self.writer = self.writer, None
        if writer is None:  # the drain hit a write error and closed the bag already
            return
        # The bag is complete before any middleware entity is torn down (tearing down a
        # subscription after the shutdown has been seen to crash the process when a peer
        # had been killed).
        try:
            metadata = writer.close()
        except BagError as exc:
            self.error = self.error or str(exc)
            self._say(f"closing the bag failed: {exc}", error=True)
            return
        finally:
            for subscription in self._subscriptions_by_topic.values():
                self.destroy_subscription(subscription)
            self._subscriptions_by_topic.clear()
            self._takers.clear()
        self._say(f"closed {self.bag_path}: {metadata.message_count} messages on "
                  f"{len(metadata.topics)} topics")

    def _say(self, text: str, error: bool = False) -> None:
        # the node may be closed after its context was shut down, when /rosout is gone
        if self.context.ok():
            (self.get_logger().error if error else self.get_logger().info)(text)
        else:
            print(f"[{'ERROR' if error else 'INFO'}] [{self.get_name()}]: {text}",
                  file=sys.stderr)

    def destroy_node(self) -> None:
        self.close_bag()
        super().destroy_node()


def _recording(prog: str) -> Lifecycle:
    """How a recording process runs (:func:`degwec_ros.node_main.spin_node`): its own
    SIGINT/SIGTERM handling (:class:`StopRequest`), a spin loop that ends on a stop request
    or a write error, the bag closed before any ROS entity is torn down, errors said in one
    line on stderr prefixed with ``prog``."""
    stop = StopRequest()

    def spin(executor, node: RecorderNode) -> int:
        stop.spin(executor, node, done=node.done.done)
        if stop.signum:
            node.get_logger().info(
                f"{signal.Signals(stop.signum).name} received: closing the bag")
        return int(node.done.result() or 0) if node.done.done() else 0

    def close(node: RecorderNode) -> int:
        node.close_bag()
        return 1 if node.error else 0

    def fatal(text: str) -> None:
        print(f"{prog}: {text}", file=sys.stderr, flush=True)

    # (its status needs no delivery: the bag is closed, and nobody waits for the status)
    return Lifecycle(spin=spin, before_teardown=close, signals=stop.installed,
                     errors=(BagError,), fatal=fatal, delivery_wait_s=0.0)


def record(args: list[str] | None = None, parameter_overrides: list[Parameter] | None = None,
           prog: str = "degwec-recorder") -> int:
    """Run a :class:`RecorderNode` in this process until SIGINT/SIGTERM or a write error.

    rclpy is initialised without its signal handlers (they would shut the context down from
    another thread while the bag is still being written); :class:`StopRequest` handles the
    signals instead.  On a stop request the spin loop ends, the bag is closed with the
    context still valid (:meth:`RecorderNode.close_bag`), and only then are the executor,
    the node and the context torn down.  Returns the exit status: 0, or 1 after a write
    error, bad parameters or a bag path that cannot be created (said in one line on
    stderr, prefixed with ``prog``).
    """
    kwargs = {"parameter_overrides": parameter_overrides} if parameter_overrides else {}
    return spin_node(functools.partial(RecorderNode, **kwargs), "recorder", args,
                     lifecycle=_recording(prog))


def main(args: list[str] | None = None) -> None:
    """Console script ``degwec-recorder``; exits with status 1 on a write error.

    ``--help`` lists the parameters and exits 0 without recording; an argument that is no
    ROS argument exits 2.
    """
    run_node(RecorderNode, "recorder", args, prog="degwec-recorder", summary=__doc__,
             params=PARAMS, lifecycle=_recording("degwec-recorder"))


if __name__ == "__main__":
    main()
