"""Live view of the DEG-WEC system in Foxglove (the Foxglove WebSocket protocol), without rclpy.

- :mod:`.channels`: the mapping of a ROS topic to a Foxglove channel (topic, schema name
  ``pkg/msg/Type``, schema encoding ``ros2msg`` with the full dependency text as the recorder
  writes it, message encoding ``cdr``).
- :mod:`.server`: :class:`FoxgloveServer`, a Foxglove WebSocket server (Foxglove SDK) that
  forwards serialized messages as they are, never blocking on a client.
- :mod:`.layouts`: the Foxglove layout shipped with the package.

The ROS node that feeds the server is :mod:`degwec_foxglove.nodes.foxglove_node`
(``degwec-foxglove``).
"""

from degwec_foxglove.channels import (
    MESSAGE_ENCODING,
    SCHEMA_ENCODING,
    ChannelSpec,
    channel_spec,
)
from degwec_foxglove.layouts import LAYOUT_NAME, layout_path, load_layout
from degwec_foxglove.server import SUBPROTOCOL, FoxgloveServer

__all__ = [
    "LAYOUT_NAME",
    "MESSAGE_ENCODING",
    "SCHEMA_ENCODING",
    "SUBPROTOCOL",
    "ChannelSpec",
    "FoxgloveServer",
    "channel_spec",
    "layout_path",
    "load_layout",
]
