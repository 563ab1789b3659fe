"""rosbag2-compatible MCAP bags (rosbag2 metadata version 9, Jazzy layout), without rclpy.

- :class:`BagWriter`: write pre-serialized CDR messages into a bag directory.
- :class:`BagReader`: read a closed bag's serialized messages in log-time order.
- :func:`repair_bag`: recover a bag left behind by a killed recorder.
- :mod:`.schema`: ``ros2msg`` schema texts and RIHS01 type hashes of installed types.
- :mod:`.qos`: QoS profiles in rosbag2's form and rosbag2's adaptation rules.
"""

from degwec_bag.errors import BagError, BagFormatError, BagWriteError
from degwec_bag.metadata import (
    BagMetadata,
    FileInfo,
    TopicInfo,
    read_metadata,
    write_metadata,
)
from degwec_bag.reader import BagMessage, BagReader, scan_mcap
from degwec_bag.repair import RepairReport, repair_bag
from degwec_bag.writer import (
    COMPRESSIONS,
    DEFAULT_CHUNK_SIZE,
    DEFAULT_COMPRESSION,
    BagWriter,
)

__all__ = [
    "BagError",
    "BagFormatError",
    "BagMessage",
    "BagMetadata",
    "BagReader",
    "BagWriteError",
    "BagWriter",
    "COMPRESSIONS",
    "DEFAULT_CHUNK_SIZE",
    "DEFAULT_COMPRESSION",
    "FileInfo",
    "RepairReport",
    "TopicInfo",
    "read_metadata",
    "repair_bag",
    "scan_mcap",
    "write_metadata",
]
