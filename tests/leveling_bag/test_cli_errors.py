"""Usage and ROS-argument errors of bag-record and bag-play: one line, non-zero exit, no
traceback, and bag-record writes nothing (a rerun must not find a half bag)."""

from __future__ import annotations

import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from leveling_bag import play
from leveling_bag.errors import BagError
from leveling_bag.play import Player
from leveling_bag.reader import BagReader
from leveling_bag.topic import Topic
from leveling_bag.writer import BagWriter

STRING_CDR = b"\x00\x01\x00\x00\x03\x00\x00\x00hi\x00"


def _command(name: str) -> list[str]:
    script = Path(sys.executable).with_name(name)
    module = "leveling_bag." + name.removeprefix("bag-")
    return [str(script)] if script.exists() else [sys.executable, "-m", module]


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("cli") / "small"
    with BagWriter(path) as writer:
        writer.add_topic(Topic("/rig/imu", "std_msgs/msg/String"))
        for i in range(10):
            writer.write("/rig/imu", STRING_CDR, 10**18 + i * 10**7, 0)
    return path


@pytest.fixture
def keep_signal_handlers() -> Iterator[None]:
    """bag-play's main installs SIGINT/SIGTERM handlers; give pytest its own back."""
    saved = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    yield
    for s, handler in saved.items():
        signal.signal(s, handler)


@pytest.mark.parametrize(
    ("options", "expected", "code"),
    [
        (["-e", "("], "bag-record: error: argument -e/--regex: '(' is not a regular", 2),
        (["-x", "["], "bag-record: error: argument -x/--exclude: '[' is not a regular", 2),
        (["--ros-args", "-r", "bad"], "bag-record: error: invalid ROS arguments: ", 1),
    ],
    ids=["regex", "exclude", "ros-args"],
)
def test_record_usage_error_writes_nothing(
    tmp_path: Path, options: list[str], expected: str, code: int
) -> None:
    argv = [*_command("bag-record"), "-o", "b1", *options]
    done = subprocess.run(argv, cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert done.returncode == code, done.stderr
    assert "Traceback" not in done.stderr
    # argparse prints its usage first; the error itself is one line, the last.
    errors = [line for line in done.stderr.splitlines() if "error" in line]
    assert errors == [done.stderr.splitlines()[-1]], done.stderr
    assert errors[0].startswith(expected)
    assert list(tmp_path.iterdir()) == []  # no b1/, so a rerun does not find "exists already"


@pytest.mark.parametrize(
    ("options", "expected"),
    [
        (["--rate", "nan"], "rate must be a positive number, got nan"),
        (["--rate", "inf"], "rate must be a positive number, got inf"),
        (["--start-offset", "nan"], "start offset must be a number of seconds >= 0, got nan"),
        (["--clock", "inf"], "clock rate must be a number of Hz >= 0, got inf"),
        (["--remap", "/rig/imu:=bad~name"], "cannot publish /rig/imu as 'bad~name': Invalid"),
        (["--ros-args", "-r", "bad"], "invalid ROS arguments: Couldn't parse remap rule"),
    ],
    ids=["rate-nan", "rate-inf", "offset-nan", "clock-inf", "remap", "ros-args"],
)
@pytest.mark.usefixtures("keep_signal_handlers")
def test_play_bad_option_is_one_line(
    bag: Path, options: list[str], expected: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert play.main([str(bag), "--wait-for-subscribers", "0", *options]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"bag-play: error: {expected}") and err.count("\n") == 1, err


@pytest.mark.parametrize(
    "options",
    [
        {"rate": float("nan")},
        {"rate": 0.0},
        {"rate": float("-inf")},
        {"start_offset_s": float("nan")},
        {"start_offset_s": float("inf")},
        {"start_offset_s": -1.0},
        {"clock_hz": float("nan")},
        {"clock_hz": -5.0},
    ],
    ids=str,
)
def test_player_rejects_non_finite_options(
    ros_context: Any, bag: Path, options: dict[str, float]
) -> None:
    import rclpy

    node = rclpy.create_node("player", context=ros_context)
    try:
        with BagReader(bag) as reader, pytest.raises(BagError, match="must be"):
            Player(node, reader, **options)
    finally:
        node.destroy_node()


def test_installed_play_shows_no_traceback(bag: Path) -> None:
    argv = [*_command("bag-play"), str(bag), "--remap", "/rig/imu:=bad~name"]
    done = subprocess.run(argv, capture_output=True, text=True, timeout=60)
    assert done.returncode == 1
    assert "Traceback" not in done.stderr
    assert done.stderr.count("\n") == 1 and "cannot publish /rig/imu" in done.stderr
