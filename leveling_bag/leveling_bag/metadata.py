"""metadata.yaml of a rosbag2 directory (version 9, storage mcap)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from .errors import BagError
from .topic import Topic

VERSION = 9
FILE_NAME = "metadata.yaml"


@dataclass
class FileSummary:
    """What one .mcap of a bag holds: its name and per-topic message counts and times."""

    path: str
    counts: dict[str, int] = field(default_factory=dict)
    start_ns: int = 0
    end_ns: int = 0
    message_count: int = field(init=False)

    def __post_init__(self) -> None:
        self.message_count = sum(self.counts.values())

    def add(self, topic: str, log_time_ns: int) -> None:
        """Count one message."""
        if not self.message_count:
            self.start_ns = self.end_ns = log_time_ns
        self.message_count += 1
        self.counts[topic] = self.counts.get(topic, 0) + 1
        self.start_ns = min(self.start_ns, log_time_ns)
        self.end_ns = max(self.end_ns, log_time_ns)


def write_metadata(bag_dir: Path, topics: list[Topic], files: list[FileSummary]) -> Path:
    """Write ``bag_dir/metadata.yaml`` describing ``files`` (in order) and ``topics``.

    Returns:
        The path written.
    """
    used = [f for f in files if f.message_count]
    start = min((f.start_ns for f in used), default=0)
    end = max((f.end_ns for f in used), default=0)
    info: dict[str, Any] = {
        "version": VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": end - start},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": sum(f.message_count for f in files),
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t.name,
                    "type": t.type,
                    "serialization_format": "cdr",
                    "offered_qos_profiles": list(t.offered_qos),
                    "type_description_hash": t.type_hash,
                },
                "message_count": sum(f.counts.get(t.name, 0) for f in files),
            }
            for t in topics
        ],
        # rosbag2's own file/message compression; MCAP chunk compression is not declared here.
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [f.path for f in files],
        "files": [
            {
                "path": f.path,
                "starting_time": {"nanoseconds_since_epoch": f.start_ns},
                "duration": {"nanoseconds": f.end_ns - f.start_ns},
                "message_count": f.message_count,
            }
            for f in files
        ],
        "custom_data": {},
        "ros_distro": "jazzy",
    }
    path = bag_dir / FILE_NAME
    tmp = path.with_suffix(".yaml.tmp")
    try:
        tmp.write_text(yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False))
        tmp.replace(path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise BagError(f"cannot write {path}: {exc.strerror or exc}") from None
    return path
