"""A full disk: every write path of the bag tools meets a real write failure.

Writing stops with one line naming the file and the cause and leaves a file bag-recover
restores up to its last complete chunk; recovering on a full disk fails in one line and
leaves the original untouched; bag-record as a process exits non-zero without a traceback.

Each test runs on two disks. ``tmpfs`` is a small mounted tmpfs, the kernel's own ENOSPC;
it is skipped, with the reason, where no tmpfs can be mounted (it needs root or
CAP_SYS_ADMIN). The other always runs: in-process, ``quota`` makes every file opened for
writing under a directory a real file whose raw ``write`` stops at the disk's capacity like
the kernel does (a short write, then ENOSPC), under the library's own buffered stream; for a
process, ``rlimit`` sets RLIMIT_FSIZE in the child (SIGXFSZ ignored), so the kernel fails
its writes past the limit with EFBIG.
"""

from __future__ import annotations

import errno
import io
import os
import random
import resource
import shutil
import signal
import subprocess
import sys
import uuid
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from leveling_bag import recover
from leveling_bag.errors import BagError
from leveling_bag.reader import BagReader
from leveling_bag.topic import Topic
from leveling_bag.writer import BagWriter
from leveling_common.interface import ISOLATED_DOMAIN_IDS

from .corpus import TYPES, _messages, intact_messages, write_base
from .test_kill import PUBLISHER, _command


@dataclass(frozen=True)
class Disk:
    """A directory that holds only so much, and how a write that does not fit fails."""

    path: Path
    cause: str  # the strerror of the failing write
    free_bytes: Callable[[], int]
    limit_child: Callable[[], None] | None = None  # preexec_fn for a process writing here


def _used_bytes(root: Path) -> int:
    return sum(p.stat().st_size for p in root.rglob("*") if p.is_file())


class _QuotaFile(io.FileIO):
    """A real file whose writes stop where the disk is full: first short, then ENOSPC."""

    def __init__(self, path: Path, mode: str, room: Callable[[], int]) -> None:
        super().__init__(path, mode)
        self._room = room

    def write(self, data: Any) -> int:
        room = self._room()
        if room <= 0:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        written = super().write(memoryview(data).cast("B")[:room])
        assert written is not None  # a blocking file
        return written


def _tmpfs(point: Path, size: int) -> Disk:
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(point)],
        capture_output=True,
        text=True,
    )
    if done.returncode:
        pytest.skip(f"cannot mount a tmpfs here for a real ENOSPC: {done.stderr.strip()}")

    def free() -> int:
        st = os.statvfs(point)
        return st.f_bavail * st.f_frsize

    return Disk(point, os.strerror(errno.ENOSPC), free)


def _quota(point: Path, size: int, monkeypatch: pytest.MonkeyPatch) -> Disk:
    real_open = Path.open

    def free() -> int:
        return size - _used_bytes(point)

    def open_(self: Path, mode: str = "r", buffering: int = -1, **text: Any) -> Any:
        if not set(mode) & set("wxa") or point not in self.absolute().parents:
            return real_open(self, mode, buffering, **text)
        assert "+" not in mode and buffering != 0, mode
        stream = io.BufferedWriter(_QuotaFile(self, mode.replace("b", "").replace("t", ""), free))
        if "b" in mode:
            return stream
        text["encoding"] = io.text_encoding(text.get("encoding"))
        return io.TextIOWrapper(stream, **text)

    monkeypatch.setattr(Path, "open", open_)
    return Disk(point, os.strerror(errno.ENOSPC), free)


def _rlimit(point: Path, size: int) -> Disk:
    def limit_child() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # the write fails instead of killing
        resource.setrlimit(resource.RLIMIT_FSIZE, (size, size))

    return Disk(point, os.strerror(errno.EFBIG), lambda: size, limit_child)


@pytest.fixture
def small_disk(
    request: pytest.FixtureRequest, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> Iterator[Callable[[int], Disk]]:
    """Make a disk of the given size (bytes) under tmp_path, of the kind the test asks for."""
    kind = request.param
    mounted: list[Path] = []

    def make(size: int) -> Disk:
        point = tmp_path / f"disk_{uuid.uuid4().hex[:6]}"
        point.mkdir()
        if kind == "quota":
            return _quota(point, size, monkeypatch)
        if kind == "rlimit":
            return _rlimit(point, size)
        disk = _tmpfs(point, size)
        mounted.append(point)
        return disk

    try:
        yield make
    finally:
        for point in mounted:
            subprocess.run(["umount", "-l", str(point)], check=False)


in_process = pytest.mark.parametrize("small_disk", ["tmpfs", "quota"], indirect=True)
as_process = pytest.mark.parametrize("small_disk", ["tmpfs", "rlimit"], indirect=True)


@in_process
def test_writer_on_a_full_disk_stops_in_one_line_and_leaves_a_recoverable_bag(
    small_disk: Callable[[int], Disk], tmp_path: Path
) -> None:
    made = small_disk(128 * 1024)
    disk = made.path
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
    assert text == f"cannot write {disk}/bag/bag_0.mcap: {made.cause}"
    with pytest.raises(BagError) as closing:
        writer.close()
    assert "\n" not in str(closing.value) and f"bag-recover {disk / 'bag'}" in str(closing.value)
    # The data are safe: recovering a copy elsewhere restores every complete chunk.
    copy = tmp_path / "copy"
    shutil.copytree(disk / "bag", copy)
    readable = intact_messages(copy)
    result = recover.recover(copy)
    assert result[0].message_count == readable.total() > 0.8 * written


def _cut_bag(path: Path) -> tuple[Path, bytes]:
    """A bag at ``path`` whose one file is cut off (it needs rebuilding), and its bytes."""
    mcap = write_base(path, "zstd") / "bag_0.mcap"
    mcap.write_bytes(mcap.read_bytes()[:-2000])
    return mcap, mcap.read_bytes()


def _check_untouched(err: str, cause: str, mcap: Path, original: bytes) -> None:
    """A failed recovery in place: one line naming the cause, the original as it was, and
    nothing else left in the bag."""
    assert err.count("\n") == 1 and err.startswith("bag-recover: error: cannot write ")
    assert cause in err and f"{mcap} is untouched" in err
    assert mcap.read_bytes() == original
    assert sorted(p.name for p in mcap.parent.iterdir()) == ["bag_0.mcap", "metadata.yaml"]


def _check_recovers(bag: Path) -> None:
    """With room again, recovery works and keeps every message an independent scan finds."""
    assert recover.main([str(bag)]) == 0
    with BagReader(bag) as reader:
        assert reader.message_count == intact_messages(bag / "bag_0.mcap.damaged").total()


@in_process
def test_recover_on_a_full_disk_fails_in_one_line_and_leaves_the_original(
    small_disk: Callable[[int], Disk], capsys: pytest.CaptureFixture[str]
) -> None:
    made = small_disk(256 * 1024)
    disk = made.path
    mcap, original = _cut_bag(disk / "bag")
    free = made.free_bytes()
    (disk / "filler").write_bytes(bytes(free - len(original) // 2))  # room for half a copy
    assert recover.main([str(mcap.parent)]) == 1
    _check_untouched(capsys.readouterr().err, made.cause, mcap, original)
    (disk / "filler").unlink()  # space again: now it works
    _check_recovers(mcap.parent)


@pytest.mark.slow
@pytest.mark.parametrize("small_disk", ["rlimit"], indirect=True)
def test_bag_recover_over_its_file_size_limit_fails_in_one_line_and_leaves_the_original(
    small_disk: Callable[[int], Disk], tmp_path: Path
) -> None:
    mcap, original = _cut_bag(tmp_path / "bag")
    made = small_disk(len(original) // 2)  # the process may write half a copy per file
    done = subprocess.run(
        [*_command("bag-recover"), str(mcap.parent)],
        preexec_fn=made.limit_child,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 1
    _check_untouched(done.stderr, made.cause, mcap, original)
    _check_recovers(mcap.parent)  # in this process: no limit


@pytest.mark.slow
@as_process
def test_bag_record_on_a_full_disk_exits_non_zero_in_one_line(
    small_disk: Callable[[int], Disk], tmp_path: Path
) -> None:
    made = small_disk(96 * 1024)
    disk = made.path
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
            preexec_fn=made.limit_child,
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
    assert errors[0].startswith(f"bag-record: error: cannot write {bag}/run_0.mcap: {made.cause}")
    assert f"bag-recover {bag}" in errors[0]
    copy = tmp_path / "copy"
    shutil.copytree(bag, copy)
    readable = intact_messages(copy)
    assert recover.recover(copy)[0].message_count == readable.total() > 100
