"""Writer details: splitting, chunk compression, chunks on disk while recording, refusals."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import yaml
from mcap.records import Message
from mcap.stream_reader import StreamReader

from leveling_bag import schema
from leveling_bag.errors import BagError
from leveling_bag.reader import BagReader
from leveling_bag.topic import Topic
from leveling_bag.writer import BagWriter, McapFile

TOPIC = Topic("/rig/position_commands", "std_msgs/msg/Float64MultiArray", (), "")
T0 = 1_700_000_000 * 10**9


def _cdr(i: int) -> bytes:
    """A Float64MultiArray [i] encoded by hand (little-endian CDR): no rclpy needed."""
    import struct

    # header; dim length 0, data_offset 0, data length 1; pad to 8; the float64
    return b"\x00\x01\x00\x00" + struct.pack("<IIIId", 0, 0, 1, 0, float(i))


def _write(bag: Path, n: int, step_ns: int, **options: object) -> None:
    with BagWriter(bag, **options) as writer:  # type: ignore[arg-type]
        writer.add_topic(TOPIC)
        for i in range(n):
            writer.write(TOPIC.name, _cdr(i), T0 + i * step_ns, T0 + i * step_ns)


def _rosbags_values(path: Path) -> list[float]:
    from rosbags.highlevel import AnyReader

    with AnyReader([path]) as reader:
        return [reader.deserialize(raw, c.msgtype).data[0] for c, _, raw in reader.messages()]


@pytest.mark.parametrize(
    ("options", "files"),
    [({"max_bag_size": 20_000}, 4), ({"max_bag_duration_s": 0.25}, 4)],
)
def test_split_by_size_and_duration(tmp_path: Path, options: dict, files: int) -> None:
    bag = tmp_path / "split"
    _write(bag, 1000, 1_000_000, chunk_interval_s=0.05, **options)  # 1 s of 1 kHz
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    names = [f"split_{k}.mcap" for k in range(len(info["relative_file_paths"]))]
    assert info["relative_file_paths"] == names
    assert len(names) >= files
    assert sum(f["message_count"] for f in info["files"]) == info["message_count"] == 1000
    assert sorted(p.name for p in bag.glob("*.mcap")) == sorted(names)
    assert _rosbags_values(bag) == [float(i) for i in range(1000)]
    with BagReader(bag) as reader:
        assert [m.log_time_ns for m in reader.messages()] == [T0 + i * 10**6 for i in range(1000)]


@pytest.mark.parametrize("compression", ["zstd", "lz4", ""])
def test_chunk_compression_is_read_by_rosbags(tmp_path: Path, compression: str) -> None:
    bag = tmp_path / "c"
    _write(bag, 500, 10_000_000, compression=compression)
    assert _rosbags_values(bag / "c_0.mcap") == [float(i) for i in range(500)]
    with BagReader(bag) as reader:
        assert reader.compression == {compression or "none"}


def test_complete_chunks_are_on_disk_while_recording(tmp_path: Path) -> None:
    """What a SIGKILL would leave: every chunk older than the chunk interval."""
    writer = BagWriter(tmp_path / "live", chunk_interval_s=0.5)
    writer.open()
    writer.add_topic(TOPIC)
    for i in range(300):  # 3 s at 100 Hz
        writer.write(TOPIC.name, _cdr(i), T0 + i * 10_000_000, 0)
    with (tmp_path / "live" / "live_0.mcap").open("rb") as stream:
        on_disk = []
        try:
            for record in StreamReader(stream).records:
                if isinstance(record, Message):
                    on_disk.append(record.log_time)
        except Exception:
            pass
    lost_s = (T0 + 299 * 10_000_000 - max(on_disk)) / 1e9
    assert on_disk == [T0 + i * 10_000_000 for i in range(len(on_disk))]
    assert lost_s <= 0.5
    writer.close()


def test_refuses_to_overwrite(tmp_path: Path) -> None:
    bag = tmp_path / "b"
    _write(bag, 3, 1)
    with pytest.raises(BagError, match="exists already"):
        BagWriter(bag).open()


def test_schema_text_and_hash_follow_rosbag2() -> None:
    text = schema.message_definition("geometry_msgs/msg/Vector3Stamped")
    parts = text.split("\n" + "=" * 80 + "\n")
    assert [p.splitlines()[0] for p in parts[1:]] == [
        "MSG: geometry_msgs/Vector3",
        "MSG: std_msgs/Header",
        "MSG: builtin_interfaces/Time",
    ]
    assert (
        parts[0]
        == (Path(schema.sys.prefix) / "share/geometry_msgs/msg/Vector3Stamped.msg").read_text()
    )
    assert schema.type_hash("sensor_msgs/msg/JointState").startswith("RIHS01_")
    assert schema.header_first("sensor_msgs/msg/Imu")
    assert not schema.header_first("std_msgs/msg/Float64MultiArray")
    with pytest.raises(BagError, match="no_such_pkg"):
        schema.message_definition("no_such_pkg/msg/Thing")


def test_misuse_of_the_writer_raises_bag_error_naming_the_bag(tmp_path: Path) -> None:
    bag = tmp_path / "misuse"
    writer, at = BagWriter(bag), re.escape(str(bag))
    with pytest.raises(BagError, match=rf"^{at} is not open: cannot write /rig/x$"):
        writer.write("/rig/x", _cdr(0), T0, T0)
    with pytest.raises(BagError, match=rf"^{at} is not open: cannot add topic {TOPIC.name}$"):
        writer.add_topic(TOPIC)
    writer.open()
    writer.add_topic(TOPIC)
    writer.write(TOPIC.name, _cdr(1), T0, T0)
    with pytest.raises(BagError, match=rf"^{at}: cannot write /rig/other: no such topic added$"):
        writer.write("/rig/other", _cdr(2), T0 + 1, T0 + 1)
    writer.close()
    with pytest.raises(BagError, match=rf"^{at} is not open: cannot write {TOPIC.name}$"):
        writer.write(TOPIC.name, _cdr(3), T0 + 2, T0 + 2)
    with pytest.raises(BagError, match=rf"^{at} is not open: cannot add topic {TOPIC.name}$"):
        writer.add_topic(TOPIC)
    # The refusals lost nothing and added nothing: the bag holds the one good message.
    assert _rosbags_values(bag) == [1.0]
    with BagReader(bag) as reader:
        assert list(reader.topics) == [TOPIC.name]


def test_misuse_of_a_single_file_raises_bag_error_naming_the_file(tmp_path: Path) -> None:
    path = tmp_path / "one.mcap"
    mcap, at = McapFile(path), re.escape(str(path))
    with pytest.raises(BagError, match=rf"^{at} is not open: cannot add topic {TOPIC.name}$"):
        mcap.add_topic(TOPIC, schema.message_definition(TOPIC.type))
    mcap.open()
    channel = mcap.add_topic(TOPIC, schema.message_definition(TOPIC.type))
    with pytest.raises(BagError, match=rf"^{at}: no channel {channel + 1}; add its topic first$"):
        mcap.write(channel + 1, _cdr(0), T0, T0)
    mcap.write(channel, _cdr(1), T0, T0)
    mcap.close()
    with pytest.raises(BagError, match=rf"^{at} is not open: cannot write to channel {channel}$"):
        mcap.write(channel, _cdr(2), T0, T0)
    messages = [r for r in StreamReader(str(path)).records if isinstance(r, Message)]
    assert [(m.channel_id, m.data) for m in messages] == [(channel, _cdr(1))]
