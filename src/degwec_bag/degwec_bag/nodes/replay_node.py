"""Replay a rosbag2 MCAP bag: republish its serialized messages with the recorded timing.

:class:`BagPlayer` is a node that opens a bag, creates one publisher per selected topic (the
message class looked up from the recorded type, the QoS the recorded publishers offered, or
an override file in rosbag2's ``--qos-profile-overrides-path`` format) and publishes the
recorded CDR bytes as they are, like ``ros2 bag play``:

- timing: the log-time gaps of the bag divided by ``rate``, on a steady wall clock (the one
  place in the system where wall time is the point); the playback thread waits on an event
  with a timeout, never busy-loops;
- ``loop`` (each pass lasts the bag's time span), ``topics`` / ``topic_regex`` /
  ``exclude_regex`` filters, ``start_offset_s``;
- ``clock_hz`` > 0: publish ``/clock`` from the bag's timeline at that wall rate (a recorded
  ``/clock`` topic is then not replayed);
- ``wait_for_subscribers_s``: before starting, wait up to this long until every publisher
  has a subscriber (so a recorder or a node started at the same time misses nothing);
- progress on the terminal.

Example::

    degwec replay runs/run1 --rate 10 --topics /degwec/plant/state /degwec/mpc/plan
    degwec-replay --ros-args -p bag_path:=runs/run1 -p rate:=2.0 -p loop:=true
    degwec-replay --ros-args --params-file replay.yaml -p bag_path:=runs/run1
"""

from __future__ import annotations

import functools
import re
import sys
import threading
import time
from typing import Any, TextIO

from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.task import Future
from rosgraph_msgs.msg import Clock

from degwec_bag import BagError, BagReader
from degwec_bag.qos import (
    QosError,
    adapt_offer_to_recorded,
    load_overrides,
    merge_override,
)
from degwec_bag.ros_glue import message_class, profile_to_rclpy, select_topics
from degwec_bag.schema import SchemaError
from degwec_ros import topics as itf
from degwec_ros.node_main import Lifecycle, run_node, spin_node
from degwec_ros.params import ParamSpec, check_change, declare_all
from degwec_ros.params import values as parameter_values

__all__ = ["PARAMS", "BagPlayer", "run_player", "main"]

_NS = 1_000_000_000

#: The player's parameters (all fixed at start-up).
PARAMS = (
    ParamSpec("bag_path", "", "bag directory to replay (required)", read_only=True),
    ParamSpec("rate", 1.0, "playback rate factor (2.0 = twice as fast) [-]", low=1e-3,
              high=1e6, read_only=True),
    ParamSpec("loop", False, "start again at the end (each pass lasts the bag's time span)",
              read_only=True),
    ParamSpec("topics", Parameter.Type.STRING_ARRAY,
              "topics to replay (unset: all, subject to topic_regex)", read_only=True),
    ParamSpec("topic_regex", "", "regular expression of topics to replay", read_only=True),
    ParamSpec("exclude_regex", "", "regular expression of topics to skip", read_only=True),
    ParamSpec("start_offset_s", 0.0, "skip this much of the bag's beginning [s of bag time]",
              low=0.0, high=1e9, read_only=True),
    ParamSpec("clock_hz", 0.0, "publish /clock from the bag timeline at this wall rate [Hz] "
              "(0: off; a recorded /clock is then not replayed)", low=0.0, high=10000.0,
              read_only=True),
    ParamSpec("qos_overrides_path", "", "YAML file of per-topic QoS overrides (rosbag2's "
              "--qos-profile-overrides-path format; empty: none)", read_only=True),
    ParamSpec("qos_depth", 1000, "history depth of volatile publishers (transient_local ones "
              "keep the last message)", low=1, high=100000, read_only=True),
    ParamSpec("wait_for_subscribers_s", 0.0, "wait up to this long for a subscriber on every "
              "topic before starting [s] (0: no wait)", low=0.0, high=1e9, read_only=True),
    ParamSpec("progress", False, "print progress to stderr", read_only=True),
    ParamSpec("autostart", True, "start playing when constructed (false: call start())",
              read_only=True),
)


class BagPlayer(Node):
    """Replay a bag; see the module docstring.

    Parameters: :data:`PARAMS` (ROS parameters, all read-only at run time; ``--help`` of
    ``degwec-replay`` lists them).
    """

    def __init__(self, progress_stream: TextIO | None = None, **kwargs: Any) -> None:
        super().__init__("degwec_player", **kwargs)
        self._specs = declare_all(self, PARAMS)
        p = parameter_values(self, self._specs)
        # (all read-only: rclpy refuses a live change before this check is reached)
        self.add_on_set_parameters_callback(lambda params: check_change(self._specs, params))
        p["topics"] = list(p["topics"] or [])  # an unset string array reads as None
        if not p["bag_path"]:
            raise ValueError("parameter bag_path is required (the bag directory to replay)")
        for key in ("topic_regex", "exclude_regex"):
            try:
                re.compile(p[key])
            except re.error as exc:
                raise ValueError(f"parameter {key}={p[key]!r}: not a regular expression: "
                                 f"{exc}") from None
        self.rate = float(p["rate"])
        self.loop = bool(p["loop"])
        self.clock_hz = float(p["clock_hz"])
        self._wait_s = float(p["wait_for_subscribers_s"])
        self._progress = bool(p["progress"])
        self._progress_stream = progress_stream or sys.stderr
        self._tty = bool(getattr(self._progress_stream, "isatty", lambda: False)())
        self.reader = BagReader(p["bag_path"])
        meta = self.reader.metadata
        #: Bag time skipped at the beginning [s].
        self.start_offset_s = float(p["start_offset_s"])
        self.start_ns = meta.starting_time_ns + int(self.start_offset_s * _NS)
        self.end_ns = meta.starting_time_ns + meta.duration_ns
        if self.start_ns > self.end_ns:
            self.reader.close()
            raise ValueError(
                f"nothing to replay: start offset {self.start_offset_s:g} s is past the end of "
                f"{p['bag_path']} ({meta.duration_ns / _NS:.3f} s of recording): expected an "
                "offset within the bag")
        overrides = load_overrides(p["qos_overrides_path"]) if p["qos_overrides_path"] else {}
        chosen = select_topics(
            [(t.name, [t.type]) for t in meta.topics], "/", p["topics"], p["topic_regex"],
            p["exclude_regex"], include_clock=True,
            always_exclude=("/clock",) if self.clock_hz > 0 else ())
        missing = [t for t in p["topics"] if t not in chosen]
        if not chosen:
            self.reader.close()
            raise ValueError(f"nothing to replay: {_describe_filter(p, self.clock_hz)} "
                             f"selects no topic of {p['bag_path']} (its topics: "
                             f"{[t.name for t in meta.topics]})")
        if missing:
            self.get_logger().warning(f"topics not in the bag: {missing}")
        self.publishers_by_topic: dict[str, Any] = {}
        for name, type_name in sorted(chosen.items()):
            info = meta.topic(name)
            try:
                msg_type = message_class(type_name)
            except SchemaError as exc:
                self.get_logger().warning(f"not replaying {name}: {exc}")
                continue
            offered = adapt_offer_to_recorded(info.offered_qos_profiles, int(p["qos_depth"]))
            if offered["durability"] == "transient_local":
                offered["depth"] = 1  # a late joiner gets the current value, as from LATCHED
            try:
                profile = merge_override(offered, overrides.get(name))
            except QosError as exc:
                raise ValueError(f"QoS override for {name}: {exc}") from None
            self.publishers_by_topic[name] = self.create_publisher(
                msg_type, name, profile_to_rclpy(profile))
        if not self.publishers_by_topic:
            self.reader.close()
            raise ValueError(f"nothing to replay: no selected topic of {p['bag_path']} has a "
                             f"known message type (selected: {sorted(chosen)})")
        self._clock_pub = (self.create_publisher(Clock, itf.TOPIC_CLOCK,
                                                 itf.CLOCK)
                           if self.clock_hz > 0 else None)
        #: Completed with the number of published messages when playback ends.
        self.done = Future()
        self.published = 0
        self.error: str = ""
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.get_logger().info(
            f"replaying {len(self.publishers_by_topic)} topics from {p['bag_path']} at "
            f"{self.rate:g}x{' (loop)' if self.loop else ''}")
        if p["autostart"]:
            self.start()

    # -- control ------------------------------------------------------------------------
    def start(self) -> None:
        """Start the playback thread (once)."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="degwec_player",
                                            daemon=True)
            self._thread.start()

    def stop(self, timeout_s: float = 5.0) -> None:
        """Stop playback and wait for the playback thread."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout_s)

    def destroy_node(self) -> None:
        self.stop()
        self.reader.close()
        super().destroy_node()

    # -- playback thread ----------------------------------------------------------------
    def _wait_for_subscribers(self) -> None:
        deadline = time.monotonic() + self._wait_s
        while not self._stop.is_set():
            waiting = [t for t, pub in self.publishers_by_topic.items()
                       if pub.get_subscription_count() == 0]
            if not waiting:
                return
            if time.monotonic() >= deadline:
                self.get_logger().warning(f"starting without subscribers on {waiting}")
                return
            self._stop.wait(0.02)

    def _run(self) -> None:
        try:
            if self._wait_s > 0:
                self._wait_for_subscribers()
            while not self._stop.is_set():
                before = self.published
                self._play_once()
                if not self.loop or self.published == before:
                    break  # a pass that published nothing would loop without end
        except BagError as exc:
            self.error = str(exc)
            self.get_logger().error(f"playback stopped: {exc}")
        except Exception as exc:  # noqa: BLE001 - context shut down under us (Ctrl-C)
            if self.context.ok():
                self.error = f"{type(exc).__name__}: {exc}"
                self.get_logger().error(f"playback failed: {self.error}")
        finally:
            if self._progress and self._tty:
                self._progress_stream.write("\n")
                self._progress_stream.flush()
            if not self.done.done():
                self.done.set_result(self.published)

    def _play_once(self) -> None:
        rate = self.rate
        start_ns = self.start_ns
        wall0 = time.monotonic_ns()
        clock_period = int(_NS / self.clock_hz) if self._clock_pub is not None else 0
        next_clock = wall0
        next_progress = wall0
        publishers = self.publishers_by_topic
        published_before = self.published

        def timeline():
            yield from self.reader.messages(topics=list(publishers), start_ns=start_ns)
            if self.loop and self.published > published_before:
                yield None  # a loop starts again at the bag's end, not at its last message

        for message in timeline():
            log_time_ns = self.end_ns if message is None else message.log_time_ns
            target = wall0 + int((log_time_ns - start_ns) / rate)
            while True:
                now = time.monotonic_ns()
                if clock_period and next_clock <= min(now, target):
                    self._publish_clock(start_ns + int((next_clock - wall0) * rate))
                    next_clock += clock_period
                    continue
                if now >= target:
                    break
                wake = min(target, next_clock) if clock_period else target
                if self._stop.wait((wake - now) / _NS):
                    return
            if message is None:
                break
            publishers[message.topic].publish(message.data)
            self.published += 1
            if self._progress and now >= next_progress:
                self._show_progress(message.log_time_ns)
                next_progress = now + (_NS // 4 if self._tty else 5 * _NS)
            if self._stop.is_set():
                return
        if self._progress:
            self._show_progress(self.end_ns)

    def _publish_clock(self, bag_time_ns: int) -> None:
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(int(bag_time_ns), _NS)
        self._clock_pub.publish(msg)

    def _show_progress(self, bag_time_ns: int) -> None:
        meta = self.reader.metadata
        elapsed = (bag_time_ns - meta.starting_time_ns) / _NS
        self._progress_stream.write(
            f"{chr(13) if self._tty else ''}[degwec replay] {elapsed:9.2f} / "
            f"{meta.duration_ns / _NS:.2f} s  x{self.rate:g}  {self.published} messages"
            f"{'' if self._tty else chr(10)}")
        self._progress_stream.flush()


def _describe_filter(p: dict[str, Any], clock_hz: float) -> str:
    """The topic selection of the parameters ``p`` in words, for a message."""
    parts = []
    if p["topics"]:
        parts.append(f"topics {list(p['topics'])}")
    if p["topic_regex"]:
        parts.append(f"regex {p['topic_regex']!r}")
    if p["exclude_regex"]:
        parts.append(f"exclude {p['exclude_regex']!r}")
    if clock_hz > 0:
        parts.append("/clock generated (not replayed)")
    return "the selection (" + ", ".join(parts) + ")" if parts else "the selection"


def _playback(prog: str) -> Lifecycle:
    """How a playback process runs (:func:`degwec_ros.node_main.spin_node`): until the bag is
    played (or Ctrl-C); status 1 on a playback error or when no message was replayed;
    errors said in one line on stderr as ``prog: error: reason``."""

    def fatal(text: str) -> None:
        print(f"{prog}: error: {text}", file=sys.stderr, flush=True)

    def spin(executor, node: BagPlayer) -> int:
        executor.spin_until_future_complete(node.done)
        if node.error:
            return 1
        if node.done.done() and node.published == 0:
            fatal("nothing replayed: the selected topics have no message at or after the "
                  f"start offset {node.start_offset_s:g} s")
            return 1
        return 0

    return Lifecycle(spin=spin, errors=(BagError,), fatal=fatal)


def run_player(args: list[str] | None = None, parameter_overrides=None,
               prog: str = "degwec replay") -> int:
    """Play a bag to the end (or Ctrl-C) in this process; returns 1 on an error or when no
    message was replayed (every message of the selected topics lies before the start
    offset), else 0 (``degwec replay``; the ``degwec-replay`` executable is :func:`main`)."""
    kwargs = {"parameter_overrides": list(parameter_overrides)} if parameter_overrides else {}
    return spin_node(functools.partial(BagPlayer, **kwargs), "replay", args,
                     lifecycle=_playback(prog))


def main(args: list[str] | None = None) -> None:
    """Console script ``degwec-replay`` (``--ros-args -p bag_path:=...``); exits with status 1
    on an error.

    ``--help`` lists the parameters and exits 0 without replaying; an argument that is no
    ROS argument exits 2.
    """
    run_node(BagPlayer, "replay", args, prog="degwec-replay", summary=__doc__, params=PARAMS,
             lifecycle=_playback("degwec-replay"))


if __name__ == "__main__":
    main()
