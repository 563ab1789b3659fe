"""A Foxglove WebSocket server that forwards serialized messages as they are, without rclpy.

:class:`FoxgloveServer` wraps the Foxglove SDK's WebSocket server (``foxglove-sdk``: the
Foxglove WebSocket protocol, subprotocol :data:`SUBPROTOCOL`) on a context of its own. Each ROS
topic becomes a channel (:class:`~degwec_foxglove.channels.ChannelSpec`);
:meth:`FoxgloveServer.send` hands a message's CDR bytes with their log time to the SDK, which
queues them per client and sends them from its own threads. Nothing here waits for a client:
a slow client loses its oldest queued messages (``backlog`` per client), and clients
connecting and leaving only change what :meth:`FoxgloveServer.subscribed` answers.

Public API: :class:`FoxgloveServer`, :data:`SUBPROTOCOL`, :data:`LEGACY_SUBPROTOCOL`.
"""

from __future__ import annotations

import threading
from typing import Any

import foxglove
from foxglove.websocket import Capability

from degwec_foxglove.channels import ChannelSpec

__all__ = ["DEFAULT_BACKLOG", "LEGACY_SUBPROTOCOL", "SUBPROTOCOL", "FoxgloveServer"]

#: WebSocket subprotocol the server speaks: the Foxglove WebSocket protocol under the name the
#: Foxglove SDK gives it (every release of foxglove-sdk accepts only this name; the messages
#: are those of ``foxglove.websocket.v1``, and the Foxglove app offers both names).
SUBPROTOCOL = "foxglove.sdk.v1"
#: The protocol's former name (foxglove_bridge of a ROS install), refused by the SDK's server.
LEGACY_SUBPROTOCOL = "foxglove.websocket.v1"
#: Messages queued per client before the oldest is dropped (the SDK's default).
DEFAULT_BACKLOG = 1024


class _Listener:
    """Server listener: notes the topics a client has just subscribed to (SDK threads).

    The SDK calls it from its own threads; it only adds to a set under a lock, which the
    owner of the server takes with :meth:`take_new_subscriptions`.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._new: set[str] = set()
        self.subscriptions = 0

    def on_subscribe(self, client: Any, channel: Any) -> None:
        with self._lock:
            self._new.add(channel.topic)
            self.subscriptions += 1

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        with self._lock:
            self.subscriptions -= 1

    def take_new_subscriptions(self) -> set[str]:
        with self._lock:
            new, self._new = self._new, set()
        return new


class FoxgloveServer:
    """A running Foxglove WebSocket server with one channel per advertised topic.

    Parameters
    ----------
    host, port
        Address to bind; ``port`` 0 takes any free port (:attr:`port` is the one in use).
    name
        Server name shown by the client.
    sim_time
        Advertise the ``time`` capability: the client's clock follows :meth:`broadcast_time`
        (the ROS sim time) instead of the log times of the messages.
    backlog
        Messages queued per client before the oldest is dropped.

    Raises
    ------
    OSError
        If the server cannot bind (e.g. the port is taken).
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 8765, *, name: str = "degwec",
                 sim_time: bool = False, backlog: int = DEFAULT_BACKLOG) -> None:
        self._context = foxglove.Context()
        self._listener = _Listener()
        try:
            self._server = foxglove.start_server(
                name=name, host=host, port=int(port),
                capabilities=[Capability.Time] if sim_time else [],
                server_listener=self._listener, context=self._context,
                message_backlog_size=int(backlog))
        except Exception as exc:  # noqa: BLE001 - the SDK raises its own error types
            raise OSError(f"cannot serve Foxglove on {host}:{port}: {exc}") from None
        self.host = host
        #: TCP port the server listens on.
        self.port = int(self._server.port)
        self._channels: dict[str, foxglove.Channel] = {}
        self._stopped = False

    @property
    def url(self) -> str:
        """``ws://host:port`` of the server."""
        return f"ws://{self.host}:{self.port}"

    @property
    def topics(self) -> list[str]:
        """Topics advertised so far, sorted."""
        return sorted(self._channels)

    @property
    def subscription_count(self) -> int:
        """Channel subscriptions of the connected clients (one client may hold several)."""
        return self._listener.subscriptions

    def advertise(self, spec: ChannelSpec) -> bool:
        """Add the channel of ``spec`` (told to connected and future clients); False if its
        topic is advertised already."""
        if spec.topic in self._channels or self._stopped:
            return False
        schema = foxglove.Schema(name=spec.schema_name, encoding=spec.schema_encoding,
                                 data=spec.schema_text.encode("utf-8"))
        self._channels[spec.topic] = foxglove.Channel(
            spec.topic, schema=schema, message_encoding=spec.message_encoding,
            context=self._context, metadata=spec.metadata)
        return True

    def subscribed(self, topic: str) -> bool:
        """True while at least one client is subscribed to the channel of ``topic``."""
        channel = self._channels.get(topic)
        return channel is not None and channel.has_sinks()

    def take_new_subscriptions(self) -> set[str]:
        """Topics some client subscribed to since the last call."""
        return self._listener.take_new_subscriptions()

    def send(self, topic: str, data: bytes, log_time_ns: int) -> None:
        """Queue a serialized message of ``topic`` for its subscribed clients, unchanged, with
        its log time [ns]; returns at once (nothing is sent without a subscriber)."""
        channel = self._channels.get(topic)
        if channel is not None:
            channel.log(data if type(data) is bytes else bytes(data), log_time=log_time_ns)

    def broadcast_time(self, time_ns: int) -> None:
        """Tell the clients the server's current time [ns] (with ``sim_time``)."""
        if not self._stopped:
            self._server.broadcast_time(int(time_ns))

    def stop(self) -> None:
        """Close the channels and stop the server (clients are disconnected); idempotent."""
        if self._stopped:
            return
        self._stopped = True
        for channel in self._channels.values():
            channel.close()
        self._server.stop()
