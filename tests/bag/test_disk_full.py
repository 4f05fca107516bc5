"""A full disk: a small tmpfs gives a real ENOSPC from the kernel.

Writing stops with one line naming the file and the cause and leaves a file bag-recover
restores up to its last complete chunk; recovering on a full disk fails in one line and
leaves the original untouched; bag-record as a process exits non-zero without a traceback.
Skipped, with the reason, where no tmpfs can be mounted (it needs root or CAP_SYS_ADMIN).
"""

from __future__ import annotations

import os
import random
import shutil
import subprocess
import sys
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from leveling_common.interface import ISOLATED_DOMAIN_IDS
from leveling_controller.bag import recover
from leveling_controller.bag.errors import BagError
from leveling_controller.bag.reader import BagReader
from leveling_controller.bag.topic import Topic
from leveling_controller.bag.writer import BagWriter

from .corpus import TYPES, _messages, intact_messages, write_base
from .test_kill import PUBLISHER, _command


@pytest.fixture
def small_disk(tmp_path: Path) -> Iterator[Callable[[int], Path]]:
    """Mount a tmpfs of the given size (bytes) under tmp_path; unmounted afterwards."""
    mounted: list[Path] = []

    def mount(size: int) -> Path:
        point = tmp_path / f"disk_{uuid.uuid4().hex[:6]}"
        point.mkdir()
        done = subprocess.run(
            ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(point)],
            capture_output=True,
            text=True,
        )
        if done.returncode:
            pytest.skip(f"cannot mount a tmpfs here for a real ENOSPC: {done.stderr.strip()}")
        mounted.append(point)
        return point

    try:
        yield mount
    finally:
        for point in mounted:
            subprocess.run(["umount", "-l", str(point)], check=False)


def test_writer_on_a_full_disk_stops_in_one_line_and_leaves_a_recoverable_bag(
    small_disk: Callable[[int], Path], tmp_path: Path
) -> None:
    disk = small_disk(128 * 1024)
    writer = BagWriter(disk / "bag", chunk_interval_s=0.1)
    writer.open()
    for topic, type_name in TYPES.items():
        writer.add_topic(Topic(topic, type_name))
    written = 0
    with pytest.raises(BagError) as exc:
        for lap in range(1000):
            for topic, t_ns, data in _messages():
                writer.write(topic, data, t_ns + lap * 10**10, t_ns)
                written += 1
    text = str(exc.value)
    assert text == f"cannot write {disk}/bag/bag_0.mcap: No space left on device"
    with pytest.raises(BagError) as closing:
        writer.close()
    assert "\n" not in str(closing.value) and f"bag-recover {disk / 'bag'}" in str(closing.value)
    # The data are safe: recovering a copy elsewhere restores every complete chunk.
    copy = tmp_path / "copy"
    shutil.copytree(disk / "bag", copy)
    readable = intact_messages(copy)
    result = recover.recover(copy)
    assert result[0].message_count == readable.total() > 0.8 * written


def test_recover_on_a_full_disk_fails_in_one_line_and_leaves_the_original(
    small_disk: Callable[[int], Path], capsys: pytest.CaptureFixture[str]
) -> None:
    disk = small_disk(256 * 1024)
    bag = write_base(disk / "bag", "zstd")
    mcap = bag / "bag_0.mcap"
    mcap.write_bytes(mcap.read_bytes()[:-2000])  # cut off: needs rebuilding
    original = mcap.read_bytes()
    free = os.statvfs(disk).f_bavail * os.statvfs(disk).f_frsize
    (disk / "filler").write_bytes(bytes(free - len(original) // 2))  # room for half a copy
    assert recover.main([str(bag)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("bag-recover: error: cannot write ")
    assert "No space left on device" in err and f"{mcap} is untouched" in err
    assert mcap.read_bytes() == original
    assert sorted(p.name for p in bag.iterdir()) == ["bag_0.mcap", "metadata.yaml"]
    (disk / "filler").unlink()  # space again: now it works
    assert recover.main([str(bag)]) == 0
    with BagReader(bag) as reader:
        assert reader.message_count == intact_messages(bag / "bag_0.mcap.damaged").total()


@pytest.mark.slow
def test_bag_record_on_a_full_disk_exits_non_zero_in_one_line(
    small_disk: Callable[[int], Path], tmp_path: Path
) -> None:
    disk = small_disk(96 * 1024)
    env = dict(
        os.environ,
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        ROS_DOMAIN_ID=str(random.choice(ISOLATED_DOMAIN_IDS)),
    )
    bag = disk / "run"
    publisher = subprocess.Popen([sys.executable, "-c", PUBLISHER], env=env)
    try:
        recorder = subprocess.run(
            [*_command("bag-record"), "-o", str(bag), "/rig/inclination", "--no-progress"],
            env=env,
            capture_output=True,
            text=True,
            timeout=120,  # at 100 Hz the disk is full in about 10 s
        )
    finally:
        publisher.kill()
        publisher.wait()
    assert recorder.returncode == 1
    assert "Traceback" not in recorder.stderr
    errors = [line for line in recorder.stderr.splitlines() if "error" in line.lower()]
    assert len(errors) == 1, recorder.stderr
    assert errors[0].startswith(f"bag-record: error: cannot write {bag}/run_0.mcap: No space")
    assert f"bag-recover {bag}" in errors[0]
    copy = tmp_path / "copy"
    shutil.copytree(bag, copy)
    readable = intact_messages(copy)
    assert recover.recover(copy)[0].message_count == readable.total() > 100
