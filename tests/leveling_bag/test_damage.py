"""Damage handling, case by case: CRC-checked reading, bag-info, refusing or skipping in
bag-play, recovery past damage, long log-time gaps, and the order of the fast reader."""

from __future__ import annotations

import heapq
import signal
from collections import Counter
from pathlib import Path

import pytest
from mcap.reader import SeekingReader

from leveling_bag import info, play, recover
from leveling_bag.errors import BagError
from leveling_bag.play import Player, survey
from leveling_bag.reader import BagReader, Damage
from leveling_bag.topic import Topic
from leveling_bag.writer import BagWriter

from .corpus import TYPES, intact_messages, layout, write_base
from .helpers import CaptureNode


def _flip(path: Path, offset: int) -> None:
    data = bytearray(path.read_bytes())
    data[offset] ^= 0x5A
    path.write_bytes(bytes(data))


@pytest.fixture(params=["zstd", ""], ids=["zstd", "uncompressed"])
def damaged(request: pytest.FixtureRequest, tmp_path: Path) -> tuple[Path, int, int]:
    """A bag whose chunk 6 fails its CRC: (bag, the chunk's byte offset, chunks in all)."""
    bag = write_base(tmp_path / "bag", request.param)
    mcap = bag / "bag_0.mcap"
    chunks = layout(mcap.read_bytes()).chunks
    start, data_start, end = chunks[5]
    _flip(mcap, (data_start + end) // 2)
    return bag, start, len(chunks)


def test_reader_refuses_a_failing_chunk_naming_file_chunk_and_offset(
    damaged: tuple[Path, int, int],
) -> None:
    bag, offset, chunks = damaged
    with BagReader(bag) as reader, pytest.raises(BagError) as exc:
        list(reader.messages())
    text = str(exc.value)
    assert f"bag_0.mcap: chunk 6 of {chunks} (byte {offset})" in text
    assert f"run `bag-recover {bag}`" in text


def test_skipping_damage_delivers_exactly_the_intact_chunks(damaged: tuple[Path, int, int]) -> None:
    bag, offset, _ = damaged
    before = intact_messages(bag)
    skipped: list[Damage] = []
    with BagReader(bag, on_damage=skipped.append) as reader:
        got = Counter((m.log_time_ns, m.data) for m in reader.messages())
        total = reader.message_count
    assert got == before
    assert [d.offset for d in skipped] == [offset]
    # What the chunk held, by its message indexes, is what is missing.
    assert sum(skipped[0].messages.values()) == total - got.total() > 0


def test_bag_info_reports_damage_not_a_healthy_count(
    damaged: tuple[Path, int, int], capsys: pytest.CaptureFixture[str]
) -> None:
    bag, offset, chunks = damaged
    assert info.main([str(bag)]) == 0
    out = capsys.readouterr().out
    held = 840 - intact_messages(bag).total()
    assert f"(unreadable: 1 damaged chunk ({held} messages))" in out
    assert f"Damage:            {bag}/bag_0.mcap: chunk 6 of {chunks} (byte {offset})" in out
    assert f"bag-recover {bag}" in out


def test_bag_play_refuses_a_damaged_bag_in_one_line(
    damaged: tuple[Path, int, int], capsys: pytest.CaptureFixture[str]
) -> None:
    bag, _, _ = damaged
    assert play.main([str(bag), "--rate", "1000"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("bag-play: error: ")
    assert "fails its CRC" in err and "bag-recover" in err and "--skip-damaged" in err


def test_player_skipping_damage_publishes_every_intact_message(
    damaged: tuple[Path, int, int],
) -> None:
    bag, _, _ = damaged
    payloads = Counter(data for (_, data), n in intact_messages(bag).items() for _ in range(n))
    node = CaptureNode()
    with BagReader(bag, on_damage=lambda _d: None) as reader:
        Player(node, reader, rate=1e9).play()
    assert Counter(node.sent) == payloads


@pytest.mark.parametrize("compression", ["zstd", ""])
def test_recover_keeps_every_intact_chunk_of_a_cut_off_file_with_an_earlier_bad_chunk(
    tmp_path: Path, compression: str, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = write_base(tmp_path / "bag", compression)
    mcap = bag / "bag_0.mcap"
    lay = layout(mcap.read_bytes())
    _flip(mcap, lay.chunks[6][1] + 3)  # chunk 7 of ~40
    mcap.write_bytes(mcap.read_bytes()[: lay.chunks[-5][0] + 20])  # cut inside a late chunk
    (bag / "metadata.yaml").unlink()
    readable = intact_messages(bag)
    assert recover.main([str(bag)]) == 0
    line = capsys.readouterr().out.splitlines()[0]
    assert f"kept {readable.total()} messages" in line
    assert "lost 1 damaged chunk holding at least" in line and "cut off" in line
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        assert Counter((t, bytes(raw)) for _, t, raw in reader.messages()) == readable
    assert (bag / "bag_0.mcap.damaged").is_file()


def test_recover_repairs_a_damaged_summary_losing_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = write_base(tmp_path / "bag", "zstd")
    mcap = bag / "bag_0.mcap"
    lay = layout(mcap.read_bytes())
    _flip(mcap, lay.summary_start + 40)
    with pytest.raises(BagError, match="damaged summary"):
        BagReader(bag).open()
    assert recover.main([str(bag)]) == 0
    assert "kept 840 messages" in capsys.readouterr().out
    with BagReader(bag) as reader:
        assert reader.message_count == 840 and not reader.check()
    assert recover.main([str(bag)]) == 0  # now intact: left alone
    assert "intact, 840 messages" in capsys.readouterr().out


def test_play_skips_a_gap_above_max_gap_and_reports_it(tmp_path: Path) -> None:
    t0, hour = 1_700_000_000 * 10**9, 3600 * 10**9
    with BagWriter(tmp_path / "gap") as writer:
        writer.add_topic(Topic("/t", "std_msgs/msg/String"))
        for i in range(10):
            writer.write("/t", b"\x00\x01\x00\x00\x01\x00\x00\x00\x00", t0 + i * 10**7, 0)
        writer.write("/t", b"\x00\x01\x00\x00\x01\x00\x00\x00\x00", t0 + 5 * hour, 0)
    node = CaptureNode()
    with BagReader(tmp_path / "gap") as reader:
        count, gaps = survey(reader, None, reader.start_ns, 60e9)
        assert count == 11 and gaps == [(t0 + 5 * hour, 5 * hour - 9 * 10**7)]

        def hang(_signum: int, _frame: object) -> None:
            raise TimeoutError("playback waited for the gap")

        old = signal.signal(signal.SIGALRM, hang)
        signal.alarm(20)  # a bound on a hang (the gap is 5 h), not a timing assertion
        try:
            Player(node, reader, rate=1.0, max_gap_s=60.0).play()
        finally:
            signal.alarm(0)
            signal.signal(signal.SIGALRM, old)
    assert len(node.sent) == 11


def _mcap_order(path: Path, topics: list[str] | None) -> list[tuple[int, bytes]]:
    with path.open("rb") as stream:
        return [
            (m.log_time, m.data)
            for _, _, m in SeekingReader(stream).iter_messages(topics=topics, log_time_order=True)
        ]


@pytest.mark.parametrize("jitter", [{}, {700: -1_500_000_000}, {10: 30 * 10**9}])
@pytest.mark.parametrize("topics", [None, ["/rig/inclination", "/rig/joint_states"]])
def test_reader_order_is_the_mcap_readers_log_time_order(
    tmp_path: Path, jitter: dict[int, int], topics: list[str] | None
) -> None:
    # jitter moves one message 1.5 s back (its chunk overlaps others) or 30 s ahead.
    bag = write_base(tmp_path / "bag", "zstd", jitter)
    with BagReader(bag) as reader:
        got = [(m.log_time_ns, m.data) for m in reader.messages(topics)]
    assert got == _mcap_order(bag / "bag_0.mcap", topics)


def test_reader_merges_split_files_in_log_time_order(tmp_path: Path) -> None:
    source = write_base(tmp_path / "one", "")
    with BagReader(source) as reader:
        everything = list(reader.messages())
    with BagWriter(tmp_path / "split", max_bag_size=20_000, chunk_interval_s=0.1) as writer:
        for topic in reader.topics.values():
            writer.add_topic(topic)
        for m in everything[::-1][:300][::-1] + everything[:-300]:  # files overlap in time
            writer.write(m.topic, m.data, m.log_time_ns, m.publish_time_ns)
    files = sorted((tmp_path / "split").glob("*.mcap"))
    assert len(files) > 2
    expected = list(heapq.merge(*(_mcap_order(f, None) for f in files), key=lambda m: m[0]))
    with BagReader(tmp_path / "split") as reader:
        assert [(m.log_time_ns, m.data) for m in reader.messages()] == expected


def test_recover_refuses_nothing_it_can_read(tmp_path: Path) -> None:
    """The leading magic and the header are damage too, not a reason to give up."""
    bag = write_base(tmp_path / "bag", "zstd")
    data = bytearray((bag / "bag_0.mcap").read_bytes())
    profile = data.index(b"ros2")
    data[profile + 1] ^= 0x40  # "rOs2": a damaged profile, not another kind of file
    (tmp_path / "profile.mcap").write_bytes(bytes(data))
    data[0:30] = bytes(30)
    (tmp_path / "head.mcap").write_bytes(bytes(data))
    for name in ("profile.mcap", "head.mcap"):
        with pytest.raises(BagError):
            BagReader(tmp_path / name).open()
        result = recover.recover(tmp_path / name)
        assert result[0].rebuilt and result[0].message_count == 840


def test_reader_reads_an_unchunked_file(tmp_path: Path) -> None:
    """Messages outside chunks (an unchunked writer) are read in log-time order too."""
    from mcap.writer import Writer

    path = tmp_path / "flat.mcap"
    cdr = b"\x00\x01\x00\x00\x03\x00\x00\x00hi\x00"
    with path.open("wb") as stream:
        writer = Writer(stream, use_chunking=False)
        writer.start(profile="ros2")
        sid = writer.register_schema("std_msgs/msg/String", "ros2msg", b"string data")
        cid = writer.register_channel("/t", "cdr", sid)
        for t_ns in (30, 10, 20):
            writer.add_message(cid, t_ns, cdr, t_ns)
        writer.finish()
    with BagReader(path) as reader:
        assert [m.log_time_ns for m in reader.messages(["/t"])] == [10, 20, 30]


def test_recover_drops_only_the_topic_whose_schema_is_damaged_with_the_summary_gone(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = write_base(tmp_path / "bag", "zstd")
    mcap = bag / "bag_0.mcap"
    with BagReader(bag) as reader:
        before = dict(reader.counts)
    data = bytearray(mcap.read_bytes())
    lay = layout(bytes(data))
    pos = next(p for p, _ in lay.definitions if data[p] == 0x03)  # the first schema record
    name_len = int.from_bytes(data[pos + 11 : pos + 15], "little")
    victim = next(
        t for t, ty in TYPES.items() if ty == data[pos + 15 : pos + 15 + name_len].decode()
    )
    data[pos + 11] ^= 0x40  # its name's length: the fields no longer fill the record
    mcap.write_bytes(bytes(data[: lay.summary_start]))  # and no summary holds a copy
    (bag / "metadata.yaml").unlink()
    assert recover.main([str(bag)]) == 0
    line = capsys.readouterr().out.splitlines()[0]
    assert f"dropped {before[victim]} messages of {victim}, no usable schema" in line
    assert "lost 0 damaged chunks," in line and "holding" not in line  # no chunk was damaged
    with BagReader(bag) as reader:
        assert dict(reader.counts) == {t: n for t, n in before.items() if t != victim}
        assert not reader.check()


@pytest.mark.parametrize("offset", [9, 12])  # the header record's length field
def test_a_damaged_record_before_the_first_chunk_is_found_and_recovered(
    offset: int, tmp_path: Path
) -> None:
    # Readers that seek through the summary never read the lead-in; rosbags and mcap's
    # stream reader read the file from the start and fail on it, so the check must not
    # call the file intact.
    bag = write_base(tmp_path / "bag", "zstd")
    mcap = bag / "bag_0.mcap"
    before = intact_messages(bag)
    _flip(mcap, offset)
    with BagReader(bag) as reader:
        found = reader.check()
    assert [d.why for d in found] == [
        "has damaged records before its first chunk (header, schemas, channels)"
    ]
    assert recover.main([str(bag)]) == 0
    with BagReader(bag) as reader:
        assert reader.check() == []
    assert intact_messages(bag) == before and before.total() > 0  # nothing lost
