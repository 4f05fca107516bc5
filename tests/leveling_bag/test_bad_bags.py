"""Bad bags give one clear line naming the file and a non-zero exit, never a traceback."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest
from mcap.writer import CompressionType, Writer

from leveling_bag import info, play, recover
from leveling_bag.errors import BagError
from leveling_bag.reader import BagReader
from leveling_bag.topic import Topic
from leveling_bag.writer import BagWriter

TOPIC = Topic("/t", "std_msgs/msg/String", (), "")
STRING_CDR = b"\x00\x01\x00\x00\x03\x00\x00\x00hi\x00"


def _good(directory: Path) -> Path:
    with BagWriter(directory) as writer:
        writer.add_topic(TOPIC)
        for i in range(200):
            writer.write("/t", STRING_CDR, 10**18 + i * 10**7, 0)
    return directory


def _foreign_mcap(path: Path, *, profile: str, schema: bool) -> Path:
    with path.open("wb") as stream:
        writer = Writer(stream, compression=CompressionType.NONE)
        writer.start(profile=profile)
        schema_id = writer.register_schema("std_msgs/msg/String", "ros2msg", b"string data")
        channel = writer.register_channel("/t", "cdr", schema_id if schema else 0)
        writer.add_message(channel, 1, STRING_CDR, 1)
        writer.finish()
    return path


def truncated(tmp: Path) -> tuple[Path, str]:
    bag = _good(tmp / "cut")
    data = (bag / "cut_0.mcap").read_bytes()
    (bag / "cut_0.mcap").write_bytes(data[: len(data) // 2])
    return bag, "cut off"


def not_mcap(tmp: Path) -> tuple[Path, str]:
    path = tmp / "notes.mcap"
    path.write_text("just some text\n")
    return path, "not an MCAP file"


def missing_schema(tmp: Path) -> tuple[Path, str]:
    return _foreign_mcap(tmp / "noschema.mcap", profile="ros2", schema=False), "has no schema"


def wrong_profile(tmp: Path) -> tuple[Path, str]:
    return _foreign_mcap(tmp / "ros1.mcap", profile="ros1", schema=True), "profile 'ros1'"


def empty_dir(tmp: Path) -> tuple[Path, str]:
    (tmp / "empty").mkdir()
    return tmp / "empty", "not a bag"


def missing(tmp: Path) -> tuple[Path, str]:
    return tmp / "nowhere", "does not exist"


def broken_metadata(tmp: Path) -> tuple[Path, str]:
    bag = _good(tmp / "meta")
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: [unclosed\n")
    return bag, "not a rosbag2 metadata file"


def metadata_info_not_a_mapping(tmp: Path) -> tuple[Path, str]:
    bag = _good(tmp / "shape")
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: [1]\n")
    return bag, "rosbag2_bagfile_information is not a mapping"


def metadata_paths_not_names(tmp: Path) -> tuple[Path, str]:
    bag = _good(tmp / "paths")
    info = "rosbag2_bagfile_information: {storage_identifier: mcap, relative_file_paths: [1]}\n"
    (bag / "metadata.yaml").write_text(info)
    return bag, "relative_file_paths is not a list of file names"


def metadata_not_a_mapping(tmp: Path) -> tuple[Path, str]:
    bag = _good(tmp / "list")
    (bag / "metadata.yaml").write_text("- 1\n- 2\n")
    return bag, "no rosbag2_bagfile_information"


def metadata_lists_missing_file(tmp: Path) -> tuple[Path, str]:
    bag = _good(tmp / "gone")
    (bag / "gone_0.mcap").unlink()
    return bag, "missing"


BAD = [
    truncated,
    not_mcap,
    missing_schema,
    wrong_profile,
    empty_dir,
    missing,
    broken_metadata,
    metadata_info_not_a_mapping,
    metadata_paths_not_names,
    metadata_not_a_mapping,
    metadata_lists_missing_file,
]


@pytest.mark.parametrize("make", BAD, ids=lambda f: f.__name__)
def test_reader_raises_bag_error_naming_the_file(
    tmp_path: Path, make: Callable[[Path], tuple[Path, str]]
) -> None:
    path, why = make(tmp_path)
    with pytest.raises(BagError, match=why) as exc, BagReader(path) as reader:
        list(reader.messages())
    assert path.name in str(exc.value)


@pytest.mark.parametrize("make", BAD, ids=lambda f: f.__name__)
@pytest.mark.parametrize("command", [info.main, play.main], ids=["bag-info", "bag-play"])
def test_cli_prints_one_line_and_fails(
    tmp_path: Path,
    make: Callable[[Path], tuple[Path, str]],
    command: Callable[[list[str]], int],
    capsys: pytest.CaptureFixture[str],
) -> None:
    path, why = make(tmp_path)
    assert command([str(path)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert why in err
    assert ": error: " in err


@pytest.mark.parametrize(
    "make", [not_mcap, wrong_profile, empty_dir, missing], ids=lambda f: f.__name__
)
def test_recover_refuses_what_it_cannot_rebuild(
    tmp_path: Path, make: Callable[[Path], tuple[Path, str]], capsys: pytest.CaptureFixture[str]
) -> None:
    path, _ = make(tmp_path)
    assert recover.main([str(path)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("bag-recover: error: ") and err.count("\n") == 1


def test_installed_command_shows_no_traceback(tmp_path: Path) -> None:
    path, why = truncated(tmp_path)
    command = Path(sys.executable).with_name("bag-info")
    argv = [str(command)] if command.exists() else [sys.executable, "-m", "leveling_bag.info"]
    done = subprocess.run([*argv, str(path)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 1
    assert "Traceback" not in done.stderr
    assert done.stderr.count("\n") == 1 and why in done.stderr
    assert f"bag-recover {path}" in done.stderr
