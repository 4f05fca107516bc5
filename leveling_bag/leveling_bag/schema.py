"""What rosbag2 stores about a message type and a topic's QoS, from the installed interfaces.

The message definition is the ``ros2msg`` text rosbag2's MCAP storage writes: the type's
.msg file followed, depth-first and in sorted order without repeats, by each dependency
behind a line of 80 ``=`` and ``MSG: pkg/Type``. The type hash is the RIHS01 string of the
type's ``.json`` file. Both are read from ``<prefix>/share/<pkg>/msg/`` of the prefixes in
AMENT_PREFIX_PATH and of this Python environment.
"""

from __future__ import annotations

import functools
import json
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from .errors import BagError

if TYPE_CHECKING:
    from rclpy.qos import QoSProfile

_INTS = (f"{s}int{n}" for s in ("", "u") for n in (8, 16, 32, 64))
PRIMITIVES = frozenset(("bool", "byte", "char", "float32", "float64", "string", "wstring", *_INTS))
DELIMITER = "=" * 80
# rmw's "infinite" duration, as rosbag2 writes it into offered_qos_profiles.
INFINITE_NS = 9223372036854775807


def _share_dirs() -> list[Path]:
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes.append(sys.prefix)
    return [Path(p, "share") for p in dict.fromkeys(prefixes)]


def split_type(type_name: str) -> tuple[str, str]:
    """Split ``pkg/msg/Type`` (or ``pkg/Type``) into package and type name.

    Raises:
        BagError: The name is not a message type name.
    """
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise BagError(f"{type_name!r} is not a message type name like 'pkg/msg/Type'")


def _interface_file(type_name: str, suffix: str) -> Path:
    pkg, name = split_type(type_name)
    for share in _share_dirs():
        path = share / pkg / "msg" / f"{name}{suffix}"
        if path.is_file():
            return path
    raise BagError(f"no {name}{suffix} for {type_name} under {[str(s) for s in _share_dirs()]}")


@functools.cache
def _msg_text(type_name: str) -> str:
    return _interface_file(type_name, ".msg").read_text()


def _field_types(type_name: str) -> list[str]:
    """Field types of a .msg, constants skipped, as ``pkg/Type`` or a primitive name."""
    pkg, _ = split_type(type_name)
    types = []
    for raw_line in _msg_text(type_name).splitlines():
        line = raw_line.split("#", 1)[0].strip()
        if not line:
            continue
        field_type, *rest = line.split()
        if rest and ("=" in rest[0] or (len(rest) > 1 and rest[1].startswith("="))):
            continue  # a constant like "byte OK=0"
        base = field_type.split("[", 1)[0].split("<=", 1)[0]
        if base in PRIMITIVES:
            types.append(base)
        elif "/" in base:
            types.append("/".join(split_type(base)))
        elif base == "Header":
            types.append("std_msgs/Header")
        else:
            types.append(f"{pkg}/{base}")
    return types


@functools.cache
def message_definition(type_name: str) -> str:
    """The full concatenated ros2msg definition of ``type_name`` as rosbag2 writes it.

    Raises:
        BagError: The type or one of its dependencies is not installed.
    """
    seen: set[str] = set()

    def append(name: str) -> str:
        text = _msg_text(name)
        for dep in sorted({t for t in _field_types(name) if t not in PRIMITIVES}):
            if dep not in seen:
                seen.add(dep)
                text += f"\n{DELIMITER}\nMSG: {dep}\n" + append(dep)
        return text

    return append(type_name)


@functools.cache
def type_hash(type_name: str) -> str:
    """The RIHS01 type hash of ``type_name`` from its installed ``.json`` description.

    Raises:
        BagError: The description is missing or has no hash for the type.
    """
    path = _interface_file(type_name, ".json")
    full = "/".join((split_type(type_name)[0], "msg", split_type(type_name)[1]))
    for entry in json.loads(path.read_text()).get("type_hashes", []):
        if entry.get("type_name") == full:
            return str(entry["hash_string"])
    raise BagError(f"{path}: no type hash for {full}")


@functools.cache
def header_first(type_name: str) -> bool:
    """Whether the message starts with a std_msgs/Header (its stamp is then the publish time)."""
    fields = _field_types(type_name)
    return bool(fields) and fields[0] == "std_msgs/Header"


def _duration(ns: int) -> dict[str, int]:
    sec, nsec = divmod(min(ns, INFINITE_NS), 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def qos_dict(profile: QoSProfile) -> dict[str, Any]:
    """One rclpy QoSProfile as a rosbag2 (metadata version 9) offered_qos_profiles entry."""
    return {
        "history": profile.history.name.lower(),
        "depth": int(profile.depth),
        "reliability": profile.reliability.name.lower(),
        "durability": profile.durability.name.lower(),
        "deadline": _duration(profile.deadline.nanoseconds),
        "lifespan": _duration(profile.lifespan.nanoseconds),
        "liveliness": profile.liveliness.name.lower(),
        "liveliness_lease_duration": _duration(profile.liveliness_lease_duration.nanoseconds),
        "avoid_ros_namespace_conventions": bool(profile.avoid_ros_namespace_conventions),
    }


def qos_yaml(profiles: list[dict[str, Any]]) -> str:
    """The channel-metadata string of a list of QoS entries (the same data as metadata.yaml)."""
    return yaml.safe_dump(profiles, sort_keys=False) if profiles else ""


@functools.cache
def message_class(type_name: str) -> Any:
    """The installed Python class of ``pkg/msg/Type``.

    Raises:
        BagError: The package or type is not installed.
    """
    import importlib

    pkg, name = split_type(type_name)
    try:
        return getattr(importlib.import_module(f"{pkg}.msg"), name)
    except (ImportError, AttributeError):
        raise BagError(f"message type {type_name} is not installed") from None
