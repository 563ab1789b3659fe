"""Bag writer, reader, repair, schema and QoS helpers (pure: no ROS graph needed)."""

from __future__ import annotations

import struct

import pytest
import yaml

from degwec_bag import (
    BagError,
    BagFormatError,
    BagReader,
    BagWriteError,
    BagWriter,
    read_metadata,
    repair_bag,
    schema,
)
from degwec_bag import qos as bag_qos

INT32 = "std_msgs/msg/Int32"
JOINT_STATE = "sensor_msgs/msg/JointState"


def int32_cdr(value: int) -> bytes:
    """CDR (little endian) of std_msgs/Int32."""
    return b"\x00\x01\x00\x00" + struct.pack("<i", value)


def write_sample(path, n=200, **kwargs):
    latched = bag_qos.make_profile(depth=1, durability="transient_local")
    with BagWriter(path, **kwargs) as bag:
        bag.add_topic("/degwec/weight_ctrl/index", INT32, [latched])
        for i in range(n):
            bag.write("/degwec/weight_ctrl/index", None, int32_cdr(i), 1_000_000 * i)
            bag.write("/degwec/test/other", INT32, int32_cdr(-i), 1_000_000 * i + 10)
    return [int32_cdr(i) for i in range(n)], [int32_cdr(-i) for i in range(n)]


# -- schema -----------------------------------------------------------------------------
def test_message_definition_has_rosbag2_dependency_layout():
    text = schema.message_definition("trajectory_msgs/msg/JointTrajectory")
    sep = "\n" + "=" * 80 + "\n"
    parts = text.split(sep)
    assert parts[0].rstrip().endswith("JointTrajectoryPoint[] points")
    names = [p.splitlines()[0] for p in parts[1:]]
    assert names == ["MSG: std_msgs/Header", "MSG: builtin_interfaces/Time",
                     "MSG: trajectory_msgs/JointTrajectoryPoint",
                     "MSG: builtin_interfaces/Duration"]


def test_type_hash_and_bad_names():
    assert schema.type_hash("std_msgs/Int32").startswith("RIHS01_")
    with pytest.raises(schema.SchemaError, match="bad message type name"):
        schema.normalize_type_name("Int32")
    with pytest.raises(schema.SchemaError, match="not_a_pkg"):
        schema.type_hash("not_a_pkg/msg/Nothing")


# -- QoS --------------------------------------------------------------------------------
def test_qos_round_trip_and_rosbag2_rules():
    latched = bag_qos.make_profile(depth=1, durability="transient_local")
    text = bag_qos.dump_profiles_yaml([latched])
    assert bag_qos.parse_profiles(text) == [latched]
    # version 8 style (integers) reads the same
    v8 = dict(latched, history=1, reliability=1, durability=1, liveliness=1)
    assert bag_qos.parse_profiles([v8]) == [latched]
    best_effort = bag_qos.make_profile(reliability="best_effort")
    request = bag_qos.adapt_request_to_offers([latched, best_effort], depth=100)
    assert (request["reliability"], request["durability"]) == ("best_effort", "volatile")
    request = bag_qos.adapt_request_to_offers([latched, latched], depth=100)
    assert (request["reliability"], request["durability"]) == ("reliable", "transient_local")
    with pytest.raises(bag_qos.QosError, match="reliability"):
        bag_qos.make_profile(reliability="sometimes")


def test_qos_override_file(tmp_path):
    path = tmp_path / "overrides.yaml"
    path.write_text("/degwec/plant/state:\n  reliability: best_effort\n  depth: 5\n")
    overrides = bag_qos.load_overrides(path)
    merged = bag_qos.merge_override(bag_qos.make_profile(), overrides["/degwec/plant/state"])
    assert (merged["reliability"], merged["depth"]) == ("best_effort", 5)
    path.write_text("/x:\n  reliabilty: reliable\n")
    with pytest.raises(bag_qos.QosError, match="unknown keys"):
        bag_qos.load_overrides(path)


# -- writer / reader --------------------------------------------------------------------
def test_round_trip_metadata_and_messages(tmp_path):
    bag = tmp_path / "run1"
    first, second = write_sample(bag, compression="zstd", chunk_size=2048)
    assert sorted(p.name for p in bag.iterdir()) == ["metadata.yaml", "run1_0.mcap"]
    doc = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    for key in ("version", "storage_identifier", "duration", "starting_time", "message_count",
                "topics_with_message_count", "compression_format", "compression_mode",
                "relative_file_paths", "files", "custom_data", "ros_distro"):
        assert key in doc
    assert doc["version"] == 9 and doc["ros_distro"] == "jazzy"
    assert doc["compression_format"] == "" and doc["compression_mode"] == ""
    topic = doc["topics_with_message_count"][0]["topic_metadata"]
    assert topic["offered_qos_profiles"][0]["durability"] == "transient_local"
    assert topic["type_description_hash"] == schema.type_hash(INT32)
    with BagReader(bag) as reader:
        messages = list(reader.messages())
        assert [m.log_time_ns for m in messages] == sorted(m.log_time_ns for m in messages)
        by_topic = {}
        for m in messages:
            by_topic.setdefault(m.topic, []).append(m.data)
        assert by_topic["/degwec/weight_ctrl/index"] == first
        assert by_topic["/degwec/test/other"] == second
        assert reader.metadata.topic("/degwec/test/other").message_count == len(second)


def test_mcap_layout_matches_rosbag2(tmp_path):
    from mcap.reader import make_reader

    bag = tmp_path / "layout"
    write_sample(bag, n=10)
    with open(bag / "layout_0.mcap", "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
    assert header.profile == "ros2"
    assert summary.statistics.message_count == 20 and summary.chunk_indexes
    for ch in summary.channels.values():
        assert ch.message_encoding == "cdr"
        assert ch.metadata["topic_type_hash"] == schema.type_hash(INT32)
        assert "offered_qos_profiles" in ch.metadata
    (sch,) = summary.schemas.values()
    assert (sch.name, sch.encoding) == (INT32, "ros2msg")
    assert sch.data.decode() == schema.message_definition(INT32)


def test_independent_reader_rosbags(tmp_path):
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    bag = tmp_path / "independent"
    first, _ = write_sample(bag, n=50, compression="lz4", chunk_size=1024)
    store = get_typestore(Stores.ROS2_JAZZY)
    with Reader(bag) as reader:
        conns = {c.topic: c for c in reader.connections}
        assert conns["/degwec/weight_ctrl/index"].msgtype == INT32
        assert conns["/degwec/weight_ctrl/index"].msgcount == 50
        values = [store.deserialize_cdr(raw, c.msgtype).data
                  for c, _, raw in reader.messages([conns["/degwec/weight_ctrl/index"]])]
    assert values == list(range(50))


def test_split_by_size_and_duration(tmp_path):
    bag = tmp_path / "split"
    with BagWriter(bag, chunk_size=1024, max_file_size=4096) as writer:
        for i in range(2000):
            writer.write("/a", INT32, int32_cdr(i), i)
    meta = read_metadata(bag)
    assert len(meta.files) > 2
    assert sum(f.message_count for f in meta.files) == meta.message_count == 2000
    with BagReader(bag) as reader:
        assert [struct.unpack("<i", m.data[4:])[0] for m in reader.messages()] == list(
            range(2000))
    bag = tmp_path / "split_t"
    with BagWriter(bag, max_file_duration_ns=10) as writer:
        for i in range(35):
            writer.write("/a", INT32, int32_cdr(i), i)
    assert [f.message_count for f in read_metadata(bag).files] == [10, 10, 10, 5]


def test_log_times_are_made_monotonic(tmp_path):
    bag = tmp_path / "order"
    with BagWriter(bag) as writer:
        for t in (5, 7, 6, 9):
            writer.write("/a", INT32, int32_cdr(t), t)
    assert writer.time_regressions == 1
    with BagReader(bag) as reader:
        assert [m.log_time_ns for m in reader.messages()] == [5, 7, 7, 9]


def test_writer_refuses_bad_input(tmp_path):
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("x")
    with pytest.raises(BagError, match="not empty"):
        BagWriter(tmp_path / "full")
    with pytest.raises(BagError, match="compression"):
        BagWriter(tmp_path / "c", compression="gzip")
    with BagWriter(tmp_path / "ok") as writer:
        with pytest.raises(BagError, match="absolute"):
            writer.add_topic("relative", INT32)
        writer.add_topic("/a", INT32)
        with pytest.raises(BagError, match="already recorded"):
            writer.add_topic("/a", JOINT_STATE)
        with pytest.raises(BagError, match="not installed|not found|not readable"):
            writer.add_topic("/b", "no_such_pkg/msg/Thing")


def test_unwritable_path_is_a_clear_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    with pytest.raises(BagWriteError, match="cannot create bag"):
        BagWriter(blocker / "bag")


def test_disk_full_is_a_clear_error(tmp_path, monkeypatch):
    writer = BagWriter(tmp_path / "full_disk", chunk_size=1024)
    writer.add_topic("/a", INT32)

    def no_space(self, data):
        raise OSError(28, "No space left on device")

    from degwec_bag import writer as writer_module
    monkeypatch.setattr(writer_module.McapFile, "_write", no_space)
    with pytest.raises(BagWriteError, match="No space left"):
        for i in range(1000):
            writer.write_channel(1, int32_cdr(i), i)
    with pytest.raises(BagWriteError):
        writer.write_channel(1, int32_cdr(0), 0)
    with pytest.raises(BagWriteError):
        writer.close()


# -- malformed bags and repair ----------------------------------------------------------
def test_malformed_bags_are_clear_errors(tmp_path):
    with pytest.raises(BagFormatError, match="not a directory"):
        BagReader(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(BagFormatError, match="metadata.yaml not found"):
        BagReader(tmp_path / "empty")
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "metadata.yaml").write_text("rosbag2_bagfile_information: {version: 9}\n")
    with pytest.raises(BagFormatError, match="not a rosbag2 metadata"):
        BagReader(bad)
    bag = tmp_path / "cut"
    write_sample(bag, n=100)
    data = (bag / "cut_0.mcap").read_bytes()
    (bag / "cut_0.mcap").write_bytes(data[: len(data) // 2])
    with pytest.raises(BagFormatError, match="repair"):
        BagReader(bag)
    (bag / "cut_0.mcap").write_bytes(b"garbage" * 10)
    with pytest.raises(BagFormatError, match="not an MCAP file|not a complete"):
        BagReader(bag)
    with pytest.raises(BagFormatError, match="bad magic"):
        repair_bag(bag)


def test_repair_recovers_complete_chunks(tmp_path):
    bag = tmp_path / "crashed"
    writer = BagWriter(bag, chunk_size=1024, compression="zstd", flush_interval_s=0)
    for i in range(500):
        writer.write("/a", INT32, int32_cdr(i), i)
    writer.flush()
    flushed = writer.message_count
    for i in range(500, 520):
        writer.write("/a", INT32, int32_cdr(i), i)  # still in the open chunk
    writer._file._stream.flush()
    # simulate SIGKILL: no close(), and cut the file in the middle of the last record
    path = bag / "crashed_0.mcap"
    data = path.read_bytes()
    path.write_bytes(data + b"\x06\x00\x10")
    report = repair_bag(bag)
    assert report.repaired == ["crashed_0.mcap"]
    with BagReader(bag) as reader:
        values = [struct.unpack("<i", m.data[4:])[0] for m in reader.messages()]
    assert values == list(range(flushed))
    assert read_metadata(bag).topic("/a").message_count == flushed
    # a second repair finds nothing to do
    assert repair_bag(bag).repaired == []


def test_chunks_are_zstd_by_default_and_none_on_request(tmp_path):
    from mcap.reader import make_reader

    for compression, expected in ((None, "zstd"), ("none", ""), ("lz4", "lz4")):
        bag = tmp_path / f"c_{compression}"
        kwargs = {} if compression is None else {"compression": compression}
        first, _ = write_sample(bag, n=300, chunk_size=1024, **kwargs)
        with open(bag / f"{bag.name}_0.mcap", "rb") as f:
            chunks = make_reader(f).get_summary().chunk_indexes
        assert len(chunks) > 1 and {c.compression for c in chunks} == {expected}
        with BagReader(bag) as reader:
            data = [m.data for m in reader.messages(topics=["/degwec/weight_ctrl/index"])]
        assert data == first


@pytest.mark.parametrize("compression", ["zstd", "none"])
def test_repair_recovers_a_file_cut_anywhere(tmp_path, compression):
    """A killed recorder's file, cut at any byte: repair keeps exactly the complete chunks."""
    from mcap.reader import make_reader

    source = tmp_path / "source"
    writer = BagWriter(source, chunk_size=1024, compression=compression, flush_interval_s=0)
    persisted = [0]  # messages in the file after each chunk written
    for i in range(400):
        writer.write("/a", INT32, int32_cdr(i), i)
        if i % 37 == 0:
            writer.write("/b", JOINT_STATE, b"\x00\x01\x00\x00" + bytes(28), i)
        if writer.persisted_message_count != persisted[-1]:
            persisted.append(writer.persisted_message_count)
    writer.close()
    persisted.append(writer.message_count)  # the last chunk, written by close()
    path = source / "source_0.mcap"
    with open(path, "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    chunk_ends = sorted(c.chunk_start_offset + c.chunk_length for c in chunks)
    assert len(chunk_ends) == len(persisted) - 1 > 10
    data = path.read_bytes()
    cuts = set(range(9, chunk_ends[-1] + 1, max(1, len(data) // 60)))
    cuts.update(end + d for end in chunk_ends[::3] for d in (-1, 0, 1))  # at chunk ends
    for cut in sorted(cuts):
        bag = tmp_path / f"cut_{cut}"
        bag.mkdir()
        (bag / f"cut_{cut}_0.mcap").write_bytes(data[:cut])
        repair_bag(bag)
        complete = persisted[sum(1 for end in chunk_ends if end <= cut)]
        with BagReader(bag) as reader:
            messages = list(reader.messages())
        assert len(messages) == complete, cut
        values = [struct.unpack("<i", m.data[4:])[0] for m in messages if m.topic == "/a"]
        assert values == list(range(len(values)))
