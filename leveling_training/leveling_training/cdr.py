"""Fast CDR decoding of the two message types pair extraction reads, a whole topic at once.

Pair extraction needs the angles of every ``geometry_msgs/msg/Vector3Stamped`` and the unit
positions and velocities of every ``sensor_msgs/msg/JointState`` of a session: some 200,000
messages. rclpy's ``deserialize_message`` builds a Python object per message and costs more
than the rest of training together. Both types have a layout that is fixed once the lengths of
their strings and sequences are known, and on a topic those lengths are the same in (nearly)
every message. So a topic is decoded in groups of messages that share one *layout*: the
first message of a group is parsed field by field (`parse_vector3_stamped`,
`parse_joint_state`, the general reference), which gives the byte offsets of every field and
the *structure* bytes that fix them (encapsulation header, string and sequence lengths,
joint names); every message of the same size with the same structure bytes has the same
offsets, so their values are columns of one (N, size) byte matrix, read with numpy views.
A message that matches no group so far opens a new one.

CDR (XCDR1 as ROS 2 writes it): a 4-byte encapsulation header (``00 01`` little endian,
``00 00`` big endian, two option bytes), then the fields, each aligned to its size relative to
the end of the header; a string is a uint32 length counting its NUL terminator, then the bytes;
a sequence is a uint32 count, then the elements (aligned to the element size only when there
is an element). Bytes after the last field are ignored, as rclpy does (its own serialiser
leaves a few there). Anything else (short data, a length beyond the end, a string without its
terminator, another encapsulation) is a `CdrError` that says which message and why.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

HEADER_BYTES = 4
# after this many groups of fewer than _SMALL_GROUP messages, decode the rest one by one
_SMALL_GROUPS, _SMALL_GROUP = 16, 64
_ENDIAN = {b"\x00\x01": "<", b"\x00\x00": ">"}


class CdrError(ValueError):
    """A message is not valid CDR of the expected type; says which and why."""


@dataclass(frozen=True)
class Vector3Stamped:
    """The fields of one geometry_msgs/msg/Vector3Stamped."""

    sec: int
    nanosec: int
    frame_id: str
    xyz: tuple[float, float, float]


@dataclass(frozen=True)
class JointState:
    """The fields of one sensor_msgs/msg/JointState."""

    sec: int
    nanosec: int
    frame_id: str
    name: tuple[str, ...]
    position: tuple[float, ...]
    velocity: tuple[float, ...]
    effort: tuple[float, ...]


@dataclass(frozen=True)
class _Layout:
    """Where a message's values lie, and which bytes fix that (offsets from the message start)."""

    size: int
    structure: tuple[tuple[int, int], ...]  # (start, stop) spans that must match the group's
    endian: str
    numbers: dict[str, tuple[int, int]]  # field -> (offset of the first float64, count)
    name: tuple[str, ...] = ()


class _Cursor:
    """Reads CDR fields of one message in order and notes the layout as it goes."""

    def __init__(self, data: bytes, what: str) -> None:
        self.data, self.what = data, what
        if len(data) < HEADER_BYTES:
            raise CdrError(f"{what}: {len(data)} bytes, shorter than the CDR header")
        kind = bytes(data[:2])
        if kind not in _ENDIAN:
            raise CdrError(f"{what}: encapsulation {kind.hex()} is not plain CDR (0001 or 0000)")
        self.endian = _ENDIAN[kind]
        self.pos = HEADER_BYTES
        self.structure: list[tuple[int, int]] = [(0, 2)]
        self.numbers: dict[str, tuple[int, int]] = {}

    def _take(self, size: int, align: int) -> int:
        start = self.pos + (-(self.pos - HEADER_BYTES) % align)
        if start + size > len(self.data):
            raise CdrError(
                f"{self.what}: cut off at byte {start} (needs {size} of {len(self.data)})"
            )
        self.pos = start + size
        return start

    def uint32(self, structural: bool = False) -> int:
        at = self._take(4, 4)
        if structural:
            self.structure.append((at, at + 4))
        return struct.unpack_from(self.endian + "I", self.data, at)[0]

    def int32(self) -> int:
        return struct.unpack_from(self.endian + "i", self.data, self._take(4, 4))[0]

    def string(self) -> str:
        """A string; its bytes are structure too (names fix a layout, and a topic's frame_id
        is the same in every message)."""
        length = self.uint32(structural=True)
        if length == 0:
            raise CdrError(f"{self.what}: a string of length 0 (CDR counts the terminator)")
        at = self._take(length, 1)
        if self.data[at + length - 1] != 0:
            raise CdrError(f"{self.what}: a string at byte {at} lacks its NUL terminator")
        self.structure.append((at, at + length))
        try:
            return bytes(self.data[at : at + length - 1]).decode()
        except UnicodeDecodeError:
            raise CdrError(f"{self.what}: a string at byte {at} is not UTF-8") from None

    def float64s(self, field: str, count: int) -> tuple[float, ...]:
        at = self._take(8 * count, 8) if count else self.pos
        self.numbers[field] = (at, count)
        return struct.unpack_from(f"{self.endian}{count}d", self.data, at)

    def float64_sequence(self, field: str) -> tuple[float, ...]:
        count = self.uint32(structural=True)
        if 8 * count > len(self.data) - self.pos:
            raise CdrError(f"{self.what}: {field} has {count} elements, beyond the message end")
        return self.float64s(field, count)

    def header(self) -> tuple[int, int, str]:
        """std_msgs/Header: stamp (int32 sec, uint32 nanosec), frame_id."""
        sec, nanosec = self.int32(), self.uint32()
        return sec, nanosec, self.string()

    def layout(self, name: tuple[str, ...] = ()) -> _Layout:
        return _Layout(self.pos, tuple(self.structure), self.endian, self.numbers, name)


def parse_vector3_stamped(data: bytes, what: str = "message") -> tuple[Vector3Stamped, _Layout]:
    """One Vector3Stamped, field by field, and its layout."""
    c = _Cursor(data, what)
    sec, nanosec, frame_id = c.header()
    x, y, z = c.float64s("xyz", 3)
    return Vector3Stamped(sec, nanosec, frame_id, (x, y, z)), c.layout()


def parse_joint_state(data: bytes, what: str = "message") -> tuple[JointState, _Layout]:
    """One JointState, field by field, and its layout (the joint names fix it too)."""
    c = _Cursor(data, what)
    sec, nanosec, frame_id = c.header()
    count = c.uint32(structural=True)
    if 5 * count > len(data) - c.pos:  # each name takes at least a length and a NUL
        raise CdrError(f"{what}: {count} joint names, beyond the message end")
    name = tuple(c.string() for _ in range(count))
    arrays = [c.float64_sequence(field) for field in ("position", "velocity", "effort")]
    msg = JointState(sec, nanosec, frame_id, name, *arrays)
    return msg, c.layout(name)


def _decode_topic(
    datas: Sequence[bytes],
    parse: Callable[[bytes, str], tuple[object, _Layout]],
    take: Callable[[_Layout, np.ndarray, str], np.ndarray],
    width: int,
    what: str,
) -> np.ndarray:
    """``take(layout, rows, where)`` -> (n, width) for every group of messages sharing a layout
    (``where`` names the group's first message for errors).

    Each group costs a pass over the messages left; once groups stay small (a topic whose
    frame_id changes with every message, say) the rest is decoded one message at a time,
    so no topic costs more than about one parse per message.
    """
    n = len(datas)
    out = np.empty((n, width))
    sizes = np.fromiter(map(len, datas), dtype=np.int64, count=n)
    todo = np.arange(n)
    small_groups = 0
    while todo.size:
        first = int(todo[0])
        where = f"{what}, message {first}"
        _, layout = parse(datas[first], where)
        size = int(sizes[first])
        if small_groups > _SMALL_GROUPS:
            row = np.frombuffer(datas[first], np.uint8)[None, :size]
            out[first] = take(layout, row, where)[0]
            todo = todo[1:]
            continue
        same_size = todo[sizes[todo] == size]
        group = datas if len(same_size) == n else [datas[i] for i in same_size]
        rows = np.frombuffer(b"".join(group), np.uint8).reshape(-1, size)
        columns = np.concatenate([np.arange(a, b) for a, b in layout.structure])
        match = (rows[:, columns] == rows[0, columns]).all(axis=1)
        out[same_size[match]] = take(layout, rows[match], where)
        small_groups += int(match.sum()) < _SMALL_GROUP
        done = np.zeros(n, bool)
        done[same_size[match]] = True
        todo = todo[~done[todo]]
    return out


def _float64_columns(layout: _Layout, rows: np.ndarray, field: str, index: int) -> np.ndarray:
    """Element ``index`` of a float64 field of every row (its bytes, viewed as floats)."""
    at = layout.numbers[field][0] + 8 * index
    column = np.ascontiguousarray(rows[:, at : at + 8]).view(layout.endian + "f8")
    return column[:, 0].astype(float)


def decode_vector3_stamped(datas: Sequence[bytes], what: str = "topic") -> np.ndarray:
    """The vectors (N, 3) [x, y, z] of many Vector3Stamped CDR messages.

    Raises:
        CdrError: a message is malformed (says which).
    """

    def take(layout: _Layout, rows: np.ndarray, where: str) -> np.ndarray:
        return np.stack([_float64_columns(layout, rows, "xyz", k) for k in range(3)], axis=1)

    return _decode_topic(datas, parse_vector3_stamped, take, 3, what)


def decode_joint_states(
    datas: Sequence[bytes], joints: Sequence[str], what: str = "topic"
) -> np.ndarray:
    """[positions of ``joints``..., velocities of ``joints``...] (N, 2 J) of JointState messages.

    Velocities are NaN in a message whose velocity array does not have one entry per name.

    Raises:
        CdrError: a message is malformed, or lacks a joint or its position (says which).
    """
    n_joints = len(joints)

    def take(layout: _Layout, rows: np.ndarray, where: str) -> np.ndarray:
        names, positions = list(layout.name), layout.numbers["position"][1]
        if not set(joints) <= set(names):
            raise CdrError(f"{where}: names {names}, need {' and '.join(joints)}")
        index = [names.index(j) for j in joints]
        if max(index) >= positions:
            raise CdrError(f"{where}: {positions} positions for the names {names}")
        out = np.full((len(rows), 2 * n_joints), np.nan)
        for k, i in enumerate(index):
            out[:, k] = _float64_columns(layout, rows, "position", i)
            if layout.numbers["velocity"][1] == len(layout.name):
                out[:, n_joints + k] = _float64_columns(layout, rows, "velocity", i)
        return out

    return _decode_topic(datas, parse_joint_state, take, 2 * n_joints, what)
