"""A bag recorded from in-process publishers reads back identically in rosbags and mcap_ros2."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from leveling_bag import schema
from leveling_bag.reader import BagReader
from leveling_bag.record import Recorder
from leveling_bag.writer import BagWriter

from .helpers import plain, poll_until, sample_messages, spin_until

N = 12  # messages per topic


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[dict]]:
    """Record N messages on each project topic type; return the bag and what was sent."""
    import random

    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    context = Context()
    rclpy.init(context=context, domain_id=random.randint(1, 101))
    bag = tmp_path_factory.mktemp("content") / "run"
    sent: list[dict] = []
    try:
        pub_node = rclpy.create_node("publisher", context=context)
        rec_node = rclpy.create_node("recorder", context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(pub_node)
        executor.add_node(rec_node)
        publishers = {
            topic: pub_node.create_publisher(type(msg), topic, 10)
            for topic, msg in sample_messages(0).items()
        }
        with BagWriter(bag, compression="zstd") as writer:
            recorder = Recorder(rec_node, writer, regex=r"^/(rig|diagnostics)")
            assert poll_until(executor, recorder, 5)
            assert spin_until(
                executor, lambda: all(p.get_subscription_count() for p in publishers.values())
            )
            for i in range(N):
                msgs = sample_messages(i)
                for topic, msg in msgs.items():
                    publishers[topic].publish(msg)
                sent.append(msgs)
                # One message per topic in flight at a time: a test of content, not of speed.
                assert spin_until(executor, lambda i=i: sum(writer.counts.values()) == 5 * (i + 1))
            recorder.destroy()
    finally:
        context.try_shutdown()
    return bag, sent


def test_directory_layout_and_metadata(recorded: tuple[Path, list[dict]]) -> None:
    bag, _ = recorded
    assert sorted(p.name for p in bag.iterdir()) == ["metadata.yaml", "run_0.mcap"]
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9
    assert info["storage_identifier"] == "mcap"
    assert info["relative_file_paths"] == ["run_0.mcap"]
    assert info["message_count"] == 5 * N
    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert set(topics) == set(sample_messages(0))
    for name, entry in topics.items():
        meta = entry["topic_metadata"]
        assert entry["message_count"] == N
        assert meta["serialization_format"] == "cdr"
        assert meta["type_description_hash"] == schema.type_hash(meta["type"])
        assert meta["type_description_hash"].startswith("RIHS01_")
        assert [q["reliability"] for q in meta["offered_qos_profiles"]] == ["reliable"], name


@pytest.mark.parametrize("target", ["directory", "mcap"])
def test_rosbags_reads_identical_content(recorded: tuple[Path, list[dict]], target: str) -> None:
    from rosbags.highlevel import AnyReader

    bag, sent = recorded
    path = bag if target == "directory" else bag / "run_0.mcap"
    got: dict[str, list] = {}
    with AnyReader([path]) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == {
            t: type(m).__module__.split(".")[0] + "/msg/" + type(m).__name__
            for t, m in sent[0].items()
        }
        for conn, _, raw in reader.messages():
            got.setdefault(conn.topic, []).append(plain(reader.deserialize(raw, conn.msgtype)))
    for topic in sent[0]:
        assert got[topic] == [plain(s[topic]) for s in sent], topic


def test_mcap_ros2_decodes_identical_content(recorded: tuple[Path, list[dict]]) -> None:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    bag, sent = recorded
    got: dict[str, list] = {}
    with (bag / "run_0.mcap").open("rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for sch, channel, _, decoded in reader.iter_decoded_messages():
            got.setdefault(channel.topic, []).append(plain(decoded))
            assert sch is not None and sch.encoding == "ros2msg"
            assert sch.data.decode() == schema.message_definition(sch.name)
    for topic in sent[0]:
        assert got[topic] == [plain(s[topic]) for s in sent], topic


def test_own_reader_times_and_decoding(recorded: tuple[Path, list[dict]]) -> None:
    bag, sent = recorded
    with BagReader(bag) as reader:
        assert reader.counts == dict.fromkeys(sent[0], N)
        assert reader.compression == {"zstd"}
        seen: dict[str, list] = {}
        last = 0
        for m, msg in reader.decoded():
            assert m.log_time_ns >= last
            last = m.log_time_ns
            seen.setdefault(m.topic, []).append(plain(msg))
            if m.topic != "/rig/position_commands":  # stamped: publish time = header stamp
                stamp = msg.header.stamp
                assert m.publish_time_ns == stamp.sec * 10**9 + stamp.nanosec
        assert reader.start_ns <= reader.end_ns == last
    for topic in sent[0]:
        assert seen[topic] == [plain(s[topic]) for s in sent], topic
