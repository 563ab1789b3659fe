"""``degwec-foxglove``: serve every topic of the system to Foxglove over its WebSocket protocol.

The node runs a Foxglove WebSocket server (:class:`~degwec_foxglove.server.FoxgloveServer`:
the Foxglove WebSocket protocol, formerly named ``foxglove.websocket.v1``, as subprotocol
``foxglove.sdk.v1``) on ``host``:``port`` and logs its address on its first lines
(``Foxglove: ws://127.0.0.1:8765 ...``; with ``port`` 0 the port the system gave).
Every topic under ``topic_prefix``, ``/clock`` and ``/diagnostics`` is advertised as a channel
with its ``ros2msg`` schema (:func:`~degwec_foxglove.channels.channel_spec`) as soon as the
ROS graph shows a publisher of it (the graph is polled every ``discovery_period_s``).

A topic is subscribed on the ROS side only while a client is subscribed to its channel, with
raw subscriptions read from a steady timer (``poll_period_s``, as the recorder does): each
message's CDR bytes are forwarded as received, stamped with the receive time on the node's
clock (with ``use_sim_time`` the latest ``/clock`` received before the message). Without a
client the node costs only its graph polling. Streams are read best effort (a slow bridge
never holds a publisher back); latched topics reliable and transient local, subscribed again
when a client subscribes, so that each new client gets their last value. The server queues
per client and drops a slow client's oldest messages; clients connecting and leaving never
reach the ROS side.

Example::

    degwec-foxglove --ros-args -p port:=0 -p use_sim_time:=true
"""

from __future__ import annotations

from typing import Any

from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from degwec_bag.qos import adapt_request_to_offers, make_profile
from degwec_bag.ros_glue import message_class, offered_profiles, profile_to_rclpy, select_topics
from degwec_bag.schema import SchemaError
from degwec_foxglove.channels import channel_spec
from degwec_foxglove.server import DEFAULT_BACKLOG, SUBPROTOCOL, FoxgloveServer
from degwec_ros import topics as itf
from degwec_ros.cdr import read_header_stamp
from degwec_ros.node_main import Lifecycle, run_node
from degwec_ros.params import ParamSpec, check_change, declare_all
from degwec_ros.params import values as parameter_values
from degwec_ros.polling import PolledGroup, never_called, take_all

__all__ = ["NODE_NAME", "PARAMS", "FoxgloveNode", "main"]

NODE_NAME = "foxglove"

#: The node's parameters (all fixed at start-up).
PARAMS = (
    ParamSpec("host", "127.0.0.1", "address the WebSocket server binds to (0.0.0.0: every "
              "interface)", read_only=True),
    ParamSpec("port", 8765, "TCP port of the WebSocket server (0: any free port; the port in "
              "use is logged)", low=0, high=65535, read_only=True),
    ParamSpec("topic_prefix", itf.DEFAULT_NAMESPACE, "namespace prefix of the topics served "
              "(with /clock and /diagnostics)", read_only=True),
    ParamSpec("discovery_period_s", 0.25, "period of the graph polling for new topics and of "
              "the check for client subscriptions [s, steady clock]", low=0.01, high=60.0,
              read_only=True),
    ParamSpec("poll_period_s", 0.02, "period at which queued messages are taken and forwarded "
              "[s, steady clock]", low=0.0005, high=1.0, read_only=True),
    ParamSpec("qos_depth", 100, "subscription history depth", low=1, high=100000,
              read_only=True),
    ParamSpec("backlog", DEFAULT_BACKLOG, "messages queued per client before its oldest is "
              "dropped", low=1, high=1_000_000, read_only=True),
)


class FoxgloveNode(Node):
    """Serve the system's topics to Foxglove clients; see the module docstring.

    Parameters: :data:`PARAMS` (ROS parameters, read-only at run time; ``--help`` of
    ``degwec-foxglove`` lists them).
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self._specs = declare_all(self, PARAMS)
        p = parameter_values(self, self._specs)
        self.add_on_set_parameters_callback(lambda params: check_change(self._specs, params))
        self.prefix = "/" + str(p["topic_prefix"]).strip("/")
        self._depth = int(p["qos_depth"])
        self._use_sim_time = bool(self.get_parameter("use_sim_time").value)
        self._clock_topic = self.resolve_topic_name(itf.TOPIC_CLOCK)
        self._diagnostics_topic = self.resolve_topic_name(itf.TOPIC_DIAGNOSTICS)
        self.server: FoxgloveServer | None = FoxgloveServer(
            str(p["host"]), int(p["port"]), name=f"degwec {self.prefix}",
            sim_time=self._use_sim_time, backlog=int(p["backlog"]))
        self.get_logger().info(
            f"Foxglove: {self.server.url} (subprotocol {SUBPROTOCOL}), serving "
            f"{self.prefix}/*, {self._clock_topic} and {self._diagnostics_topic}"
            f"{' on sim time' if self._use_sim_time else ''}")
        self._types: dict[str, str] = {}
        self._latched: set[str] = set()
        self._warned: set[str] = set()
        self._ros_subscriptions: dict[str, Any] = {}
        self._group = PolledGroup()
        self._sim_time_ns: int | None = None
        #: Messages forwarded so far.
        self.forwarded = 0
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._discovery_timer = self.create_timer(float(p["discovery_period_s"]),
                                                  self._discover, clock=steady)
        self._poll_timer = self.create_timer(float(p["poll_period_s"]), self._forward,
                                             clock=steady)
        self._discover()

    # -- discovery ----------------------------------------------------------------------
    def _discover(self) -> None:
        """Advertise new topics, then follow the clients' subscriptions on the ROS side."""
        server = self.server
        if server is None:
            return
        available = self.get_topic_names_and_types()
        wanted = select_topics(available, self.prefix)
        wanted.update(select_topics(available, self.prefix, topics=[self._diagnostics_topic]))
        added = []
        for name, type_name in sorted(wanted.items()):
            if name in self._types or self.count_publishers(name) == 0:
                continue
            try:
                spec = channel_spec(name, type_name)
            except SchemaError as exc:
                if name not in self._warned:
                    self._warned.add(name)
                    self.get_logger().warning(f"not serving {name} ({type_name}): {exc}")
                continue
            self._types[name] = type_name
            server.advertise(spec)
            added.append(name)
        if added:
            self.get_logger().info(f"serving {len(self._types)} topics (new: {', '.join(added)})")
        self._follow_clients(server)

    def _follow_clients(self, server: FoxgloveServer) -> None:
        """Subscribe the topics some client is subscribed to, drop the others; a latched
        topic a client has just subscribed to is subscribed again (its last value is
        delivered anew)."""
        fresh = server.take_new_subscriptions()
        for name in self._types:
            wanted = server.subscribed(name) or (self._use_sim_time and name == self._clock_topic)
            if name in self._ros_subscriptions and (not wanted or (name in fresh
                                                               and name in self._latched)):
                self.destroy_subscription(self._ros_subscriptions.pop(name))
            if wanted and name not in self._ros_subscriptions:
                self._subscribe(name)

    def _subscribe(self, name: str) -> None:
        offers = offered_profiles(self, name)
        request = adapt_request_to_offers(offers, self._depth)
        if request["durability"] == "transient_local":
            self._latched.add(name)
        else:  # a stream: best effort, the publisher never waits for the bridge
            request = make_profile(depth=self._depth, reliability="best_effort",
                                   durability="volatile")
        try:
            msg_type = message_class(self._types[name])
        except SchemaError:
            return
        self._ros_subscriptions[name] = self.create_subscription(
            msg_type, name, never_called, profile_to_rclpy(request), raw=True,
            callback_group=self._group)

    @property
    def served_topics(self) -> list[str]:
        """Topics advertised to the clients."""
        return sorted(self._types)

    @property
    def subscribed_topics(self) -> list[str]:
        """Topics currently subscribed on the ROS side."""
        return sorted(self._ros_subscriptions)

    # -- forwarding ---------------------------------------------------------------------
    def _forward(self) -> None:
        """Take every queued message, in reception order, and hand it to the server.

        Log time: without sim time the middleware's reception time stamp (system clock, the
        node's ROS time); with sim time the latest /clock received before the message (the
        node's clock at this poll until a /clock has been received).
        """
        server = self.server
        if server is None or not self._ros_subscriptions:
            return
        batch: list[tuple[int, str, bytes]] = []
        for name, subscription in self._ros_subscriptions.items():
            batch.extend((info["received_timestamp"], name, data)
                         for data, info in take_all(subscription, raw=True))
        if not batch:
            return
        batch.sort(key=_first)
        send = server.send
        if not self._use_sim_time:
            for received, name, data in batch:
                send(name, data, received)
        else:
            sim = self._sim_time_ns
            if sim is None:
                sim = self.get_clock().now().nanoseconds
            clock_topic = self._clock_topic
            for _, name, data in batch:
                if name == clock_topic:
                    stamp = read_header_stamp(data)
                    if stamp is not None and stamp > sim:
                        sim = stamp
                send(name, data, sim)
            if sim != self._sim_time_ns:
                self._sim_time_ns = sim
                server.broadcast_time(sim)
        self.forwarded += len(batch)

    # -- shutdown -----------------------------------------------------------------------
    def stop_server(self) -> None:
        """Stop the WebSocket server (clients are disconnected); idempotent."""
        server, self.server = self.server, None
        if server is not None:
            server.stop()

    def destroy_node(self) -> None:
        self.stop_server()
        super().destroy_node()


def _first(item: tuple) -> int:
    return item[0]


def _serving() -> Lifecycle:
    """How the bridge runs: the system's defaults, the server stopped before the node's ROS
    entities are torn down, a server that cannot bind said in one line (exit 1)."""

    def close(node: FoxgloveNode) -> int:
        node.stop_server()
        return 0

    return Lifecycle(before_teardown=close, errors=(OSError,))


def main(args: list[str] | None = None) -> None:
    """Console script ``degwec-foxglove``.

    ``--help`` lists the parameters and exits 0; an argument that is no ROS argument exits 2;
    a port that cannot be bound exits 1 with one line.
    """
    run_node(FoxgloveNode, NODE_NAME, args, prog="degwec-foxglove", summary=__doc__,
             params=PARAMS, lifecycle=_serving())


if __name__ == "__main__":
    main()
