"""The mapping of ROS 2 topics to Foxglove channels, without rclpy.

A Foxglove channel of a ROS 2 topic carries the topic's name, the schema name
``pkg/msg/Type``, the schema encoding ``ros2msg`` with the full ``.msg`` dependency text (the
text a rosbag2 MCAP file stores, :func:`degwec_bag.schema.message_definition`) and the message
encoding ``cdr``: a client decodes the serialized bytes as they travel on the ROS graph, and a
recorded bag opens in Foxglove with the same schemas.

Public API: :class:`ChannelSpec`, :func:`channel_spec`, :data:`SCHEMA_ENCODING`,
:data:`MESSAGE_ENCODING`.
"""

from __future__ import annotations

import dataclasses

from degwec_bag.schema import SchemaError, message_definition, normalize_type_name, type_hash

__all__ = ["MESSAGE_ENCODING", "SCHEMA_ENCODING", "ChannelSpec", "channel_spec"]

#: Schema encoding of a ROS 2 message definition (the ``.msg`` text with its dependencies).
SCHEMA_ENCODING = "ros2msg"
#: Message encoding of serialized ROS 2 messages.
MESSAGE_ENCODING = "cdr"


@dataclasses.dataclass(frozen=True)
class ChannelSpec:
    """What a Foxglove client is told of one ROS topic (the ``advertise`` of its channel)."""

    topic: str
    """Absolute ROS topic name, e.g. ``/degwec/plant/state``."""
    schema_name: str
    """Message type as ``pkg/msg/Type``."""
    schema_text: str
    """Full ``ros2msg`` definition: the type's ``.msg`` text, then each dependency's after a
    line of 80 ``=`` and ``MSG: pkg/Type``."""
    type_hash: str = ""
    """RIHS01 type description hash ("" when the installed type has none)."""
    schema_encoding: str = SCHEMA_ENCODING
    message_encoding: str = MESSAGE_ENCODING

    @property
    def metadata(self) -> dict[str, str]:
        """Channel metadata: the type hash, as a rosbag2 MCAP channel stores it."""
        return {"topic_type_hash": self.type_hash} if self.type_hash else {}


def channel_spec(topic: str, type_name: str) -> ChannelSpec:
    """The Foxglove channel of ``topic`` carrying ``type_name`` (``pkg/Type`` or
    ``pkg/msg/Type``).

    Raises
    ------
    SchemaError
        If the type or one of its dependencies is not installed.
    """
    if not topic.startswith("/"):
        raise SchemaError(f"topic name {topic!r} is not absolute")
    name = normalize_type_name(type_name)
    text = message_definition(name)
    try:
        digest = type_hash(name)
    except SchemaError:
        digest = ""
    return ChannelSpec(topic=topic, schema_name=name, schema_text=text, type_hash=digest)
