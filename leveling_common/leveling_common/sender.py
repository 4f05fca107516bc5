"""A subscription whose callback is told which publisher sent each message (its GID).

rmw hands every message over with the sending publisher's GID, but rclpy 7.1.6 (Jazzy)
drops it: its ``MessageInfo`` has timestamps and sequence numbers only (rclpy added
``publisher_gid`` upstream in 2025, ros2/rclpy#1466, after the Jazzy wheels). This
subscription therefore takes each message itself: it is a ``Waitable`` that puts an rcl
subscription into the executor's wait set and, when it is ready, calls rcl's
``rcl_take_serialized_message`` through ctypes, which fills rmw's message info, GID
included; the bytes are deserialised by rclpy. The GID is the one
``Node.get_publishers_info_by_topic`` lists as the publisher's ``endpoint_gid``.

Created with ``create_sender_subscription`` and destroyed with ``destroy`` before its node.
"""

from __future__ import annotations

import ctypes
import ctypes.util
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message
from rclpy.type_support import check_is_valid_msg_type
from rclpy.waitable import NumberOfEntities, Waitable

if TYPE_CHECKING:
    from rclpy.node import Node

GID_SIZE = 16  # RMW_GID_STORAGE_SIZE in Jazzy's rmw/types.h
_RCL_RET_OK = 0
_RCL_RET_SUBSCRIPTION_TAKE_FAILED = 401


class _Allocator(ctypes.Structure):  # rcutils_allocator_t
    _fields_ = [
        ("allocate", ctypes.c_void_p),
        ("deallocate", ctypes.c_void_p),
        ("reallocate", ctypes.c_void_p),
        ("zero_allocate", ctypes.c_void_p),
        ("state", ctypes.c_void_p),
    ]


class _Bytes(ctypes.Structure):  # rcutils_uint8_array_t, rcl_serialized_message_t
    _fields_ = [
        ("buffer", ctypes.POINTER(ctypes.c_uint8)),
        ("buffer_length", ctypes.c_size_t),
        ("buffer_capacity", ctypes.c_size_t),
        ("allocator", _Allocator),
    ]


class _Gid(ctypes.Structure):  # rmw_gid_t
    _fields_ = [
        ("implementation_identifier", ctypes.c_char_p),
        ("data", ctypes.c_uint8 * GID_SIZE),
    ]


class _MessageInfo(ctypes.Structure):  # rmw_message_info_t
    _fields_ = [
        ("source_timestamp", ctypes.c_int64),
        ("received_timestamp", ctypes.c_int64),
        ("publication_sequence_number", ctypes.c_uint64),
        ("reception_sequence_number", ctypes.c_uint64),
        ("publisher_gid", _Gid),
        ("from_intra_process", ctypes.c_bool),
        ("_spare", ctypes.c_uint8 * 64),  # room should a later rmw append a field
    ]


def _library(name: str) -> ctypes.CDLL:
    """rcl's libraries as rclpy loaded them (the wheels' lib folder), else the system's."""
    import rclpy

    for folder in (Path(rclpy.__file__).resolve().parents[3], Path(rclpy.__file__).parent):
        candidate = folder / f"lib{name}.so"
        if candidate.exists():
            return ctypes.CDLL(str(candidate))
    found = ctypes.util.find_library(name)
    if found is None:
        raise OSError(f"lib{name}.so not found")
    return ctypes.CDLL(found)


_rcl = _library("rcl")
_rcutils = _library("rcutils")
_rcl.rcl_take_serialized_message.argtypes = [
    ctypes.c_void_p,
    ctypes.POINTER(_Bytes),
    ctypes.POINTER(_MessageInfo),
    ctypes.c_void_p,
]
_rcl.rcl_take_serialized_message.restype = ctypes.c_int32
_rcutils.rcutils_get_default_allocator.restype = _Allocator
_rcutils.rcutils_uint8_array_init.argtypes = [
    ctypes.POINTER(_Bytes),
    ctypes.c_size_t,
    ctypes.POINTER(_Allocator),
]
_rcutils.rcutils_uint8_array_init.restype = ctypes.c_int32
_rcutils.rcutils_uint8_array_fini.argtypes = [ctypes.POINTER(_Bytes)]
_rcutils.rcutils_uint8_array_fini.restype = ctypes.c_int32


class SenderSubscription(Waitable):
    """Subscription calling ``callback(msg, publisher_gid: bytes)`` for every message."""

    def __init__(
        self,
        node: Node,
        msg_type: Any,
        topic: str,
        qos: QoSProfile,
        callback: Callable[[Any, bytes], None],
    ) -> None:
        super().__init__(node.default_callback_group)
        self.msg_type, self.callback = msg_type, callback
        check_is_valid_msg_type(msg_type)
        with node.handle:
            self._handle = _rclpy.Subscription(
                node.handle, msg_type, topic, qos.get_c_qos_profile()
            )
        self.topic_name: str = self._handle.get_topic_name()
        self._index: int | None = None
        self._ready = False
        self.malformed = 0  # messages that did not deserialise (dropped)
        self.take_errors = 0  # takes rcl refused
        self._buffer = _Bytes()
        allocator = _rcutils.rcutils_get_default_allocator()
        if _rcutils.rcutils_uint8_array_init(ctypes.byref(self._buffer), 256, allocator):
            raise MemoryError("cannot allocate the take buffer")

    # ------------------------------------------------------------------ Waitable
    def is_ready(self, wait_set: Any) -> bool:
        if self._index is not None and wait_set.is_ready("subscription", self._index):
            self._ready = True
        return self._ready

    def take_data(self) -> list[tuple[Any, bytes]]:
        """Every message queued now, each with its publisher's GID."""
        if not self._ready:
            return []
        self._ready = False
        taken = []
        with self._handle:
            while (item := self._take_one()) is not None:
                if item[0] is not None:
                    taken.append(item)
        return taken

    async def execute(self, taken_data: list[tuple[Any, bytes]]) -> None:
        for msg, gid in taken_data:
            self.callback(msg, gid)

    def get_num_entities(self) -> NumberOfEntities:
        return NumberOfEntities(num_subs=1)

    def add_to_wait_set(self, wait_set: Any) -> None:
        with self._handle:
            self._index = wait_set.add_subscription(self._handle)

    def __enter__(self) -> None:
        self._handle.__enter__()

    def __exit__(self, *exc: object) -> None:
        self._handle.__exit__(*exc)

    # ------------------------------------------------------------------ own
    def get_publisher_count(self) -> int:
        return int(self._handle.get_publisher_count())

    def destroy(self) -> None:
        """Release the rcl subscription and the buffer (before the node is destroyed)."""
        self._handle.destroy_when_not_in_use()
        if self._buffer.buffer:
            _rcutils.rcutils_uint8_array_fini(ctypes.byref(self._buffer))

    def _take_one(self) -> tuple[Any, bytes] | None:
        """The next message and its GID; None when the queue is empty or rcl fails.

        A message that does not deserialise comes back as (None, gid) and is counted in
        ``malformed``: anyone on the graph can send any bytes under the type's name, and
        one bad message must not stop the node (nor hide the ones behind it).
        """
        info = _MessageInfo()
        ret = _rcl.rcl_take_serialized_message(
            self._handle.pointer, ctypes.byref(self._buffer), ctypes.byref(info), None
        )
        if ret == _RCL_RET_SUBSCRIPTION_TAKE_FAILED:
            return None
        if ret != _RCL_RET_OK:
            self.take_errors += 1  # nothing to deliver; the next wake-up tries again
            return None
        data = ctypes.string_at(self._buffer.buffer, self._buffer.buffer_length)
        gid = bytes(info.publisher_gid.data)
        try:
            return deserialize_message(data, self.msg_type), gid
        except Exception:  # rclpy raises RMWError and others on bad CDR
            self.malformed += 1
            return None, gid


def create_sender_subscription(
    node: Node,
    msg_type: Any,
    topic: str,
    qos: QoSProfile | int,
    callback: Callable[[Any, bytes], None],
) -> SenderSubscription:
    """A ``SenderSubscription`` added to ``node``'s waitables (so its executor serves it)."""
    profile = qos if isinstance(qos, QoSProfile) else QoSProfile(depth=qos)
    sub = SenderSubscription(node, msg_type, topic, profile, callback)
    node.add_waitable(sub)
    return sub
