"""The fast CDR decoder of pair extraction, held to rclpy's deserialize_message."""

from __future__ import annotations

import numpy as np
import pytest
from geometry_msgs.msg import Vector3Stamped
from mcap_ros2._dynamic import serialize_dynamic
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from leveling_bag import schema
from leveling_training.cdr import (
    CdrError,
    decode_joint_states,
    decode_vector3_stamped,
    parse_joint_state,
    parse_vector3_stamped,
)

JOINTS = ("unit_x", "unit_y")


def _encoder(type_name: str):
    return serialize_dynamic(type_name, schema.message_definition(type_name))[type_name]


def _text(rng: np.random.Generator, n: int) -> str:
    return "".join(rng.choice(list("abcxyz_/é"), n)) if n else ""


def random_vectors(rng: np.random.Generator, n: int) -> list[dict]:
    """Vector3Stamped dicts with frame_ids of every length modulo 8 (the vector's alignment)."""
    return [
        {
            "header": {
                "stamp": {"sec": int(rng.integers(-(2**31), 2**31)), "nanosec": int(k * 7919)},
                "frame_id": _text(rng, k % 11),
            },
            "vector": dict(zip("xyz", rng.normal(0, 0.1, 3).tolist(), strict=True)),
        }
        for k in range(n)
    ]


def random_joint_states(rng: np.random.Generator, n: int) -> list[dict]:
    """JointState dicts: odd name and frame_id lengths, extra joints, empty arrays."""
    out = []
    for k in range(n):
        names = [*JOINTS, *(_text(rng, int(m)) + "j" for m in rng.integers(0, 6, k % 3))]
        order = rng.permutation(len(names)).tolist()
        names = [names[i] for i in order]
        count = len(names)
        out.append(
            {
                "header": {"stamp": {"sec": k, "nanosec": 17 * k}, "frame_id": _text(rng, k % 5)},
                "name": names,
                "position": rng.normal(0, 0.05, count).tolist(),
                "velocity": rng.normal(0, 1e-3, count).tolist() if k % 4 else [],
                "effort": rng.normal(0, 1.0, count).tolist() if k % 3 == 0 else [],
            }
        )
    return out


def _as_message(cls, fields: dict):
    msg = cls()
    msg.header.stamp.sec = fields["header"]["stamp"]["sec"]
    msg.header.stamp.nanosec = fields["header"]["stamp"]["nanosec"]
    msg.header.frame_id = fields["header"]["frame_id"]
    if cls is Vector3Stamped:
        for axis, value in fields["vector"].items():
            setattr(msg.vector, axis, value)
    else:
        msg.name = fields["name"]
        msg.position, msg.velocity, msg.effort = (
            fields[k] for k in ("position", "velocity", "effort")
        )
    return msg


@pytest.fixture(scope="module")
def vector_bytes() -> list[bytes]:
    """Exact CDR from the bag's serialiser and rclpy's (which leaves trailing bytes)."""
    rng = np.random.default_rng(3)
    fields = random_vectors(rng, 300)
    encode = _encoder("geometry_msgs/msg/Vector3Stamped")
    exact = [encode(f) for f in fields[:150]]
    by_rclpy = [serialize_message(_as_message(Vector3Stamped, f)) for f in fields[150:]]
    return exact + by_rclpy


@pytest.fixture(scope="module")
def joint_bytes() -> list[bytes]:
    rng = np.random.default_rng(4)
    fields = random_joint_states(rng, 300)
    encode = _encoder("sensor_msgs/msg/JointState")
    exact = [encode(f) for f in fields[:150]]
    by_rclpy = [serialize_message(_as_message(JointState, f)) for f in fields[150:]]
    return exact + by_rclpy


def rclpy_joint_rows(datas: list[bytes]) -> np.ndarray:
    """[positions, velocities] of JOINTS per message by rclpy (NaN velocities if none)."""
    rows = []
    for data in datas:
        ref = deserialize_message(data, JointState)
        k = [list(ref.name).index(j) for j in JOINTS]
        vel = [ref.velocity[i] for i in k] if len(ref.velocity) == len(ref.name) else [np.nan] * 2
        rows.append([*(ref.position[i] for i in k), *vel])
    return np.array(rows)


def test_field_parsers_equal_rclpy(vector_bytes: list[bytes], joint_bytes: list[bytes]) -> None:
    for data in vector_bytes:
        ref = deserialize_message(data, Vector3Stamped)
        msg, _ = parse_vector3_stamped(data)
        assert (msg.sec, msg.nanosec, msg.frame_id) == (
            ref.header.stamp.sec,
            ref.header.stamp.nanosec,
            ref.header.frame_id,
        )
        assert msg.xyz == (ref.vector.x, ref.vector.y, ref.vector.z)
    for data in joint_bytes:
        ref = deserialize_message(data, JointState)
        msg, _ = parse_joint_state(data)
        assert (msg.sec, msg.nanosec, msg.frame_id) == (
            ref.header.stamp.sec,
            ref.header.stamp.nanosec,
            ref.header.frame_id,
        )
        assert msg.name == tuple(ref.name)
        assert msg.position == tuple(ref.position)
        assert msg.velocity == tuple(ref.velocity)
        assert msg.effort == tuple(ref.effort)


def test_topic_decoders_equal_rclpy_on_mixed_layouts(
    vector_bytes: list[bytes], joint_bytes: list[bytes]
) -> None:
    """Many layouts in one topic, interleaved; plus a long run of one layout (the fast case)."""
    rng = np.random.default_rng(5)
    vectors = vector_bytes + [vector_bytes[7]] * 500
    order = rng.permutation(len(vectors))
    vectors = [vectors[i] for i in order]
    refs = [deserialize_message(d, Vector3Stamped).vector for d in vectors]
    expected = np.array([[v.x, v.y, v.z] for v in refs])
    np.testing.assert_array_equal(decode_vector3_stamped(vectors), expected)

    joints = joint_bytes + [joint_bytes[5]] * 500
    joints = [joints[i] for i in rng.permutation(len(joints))]
    decoded = decode_joint_states(joints, JOINTS)
    np.testing.assert_array_equal(decoded, rclpy_joint_rows(joints))
    assert np.isnan(decoded[:, 2:]).any() and np.isfinite(decoded[:, 2:]).any()


def test_big_endian_cdr() -> None:
    fields = random_vectors(np.random.default_rng(6), 2)[1]
    little = _encoder("geometry_msgs/msg/Vector3Stamped")(fields)
    # byte-swap by hand: header 00 00, then each field in big-endian order
    body = bytearray(little)
    body[0:4] = b"\x00\x00\x00\x00"
    for start, size in ((4, 4), (8, 4), (12, 4)):
        body[start : start + size] = body[start : start + size][::-1]
    length = int.from_bytes(little[12:16], "little")
    at = 4 + ((12 + length + 7) // 8) * 8
    for k in range(3):
        body[at + 8 * k : at + 8 * k + 8] = body[at + 8 * k : at + 8 * k + 8][::-1]
    ref = deserialize_message(bytes(little), Vector3Stamped).vector
    np.testing.assert_array_equal(decode_vector3_stamped([bytes(body)]), [[ref.x, ref.y, ref.z]])


def _joint(**fields) -> bytes:
    base = {"name": list(JOINTS), "position": [0.1, 0.2], "velocity": [0.0, 0.0]}
    return _encoder("sensor_msgs/msg/JointState")({**base, **fields})


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (b"\x00\x01", "shorter than the CDR header"),
        (b"\x00\x03\x00\x00" + bytes(60), "not plain CDR"),
        (_joint()[:40], "cut off"),
        (_joint()[:-1], "cut off"),
        (_joint()[:20] + (1000).to_bytes(4, "little") + _joint()[24:], "joint names"),
        (_joint().replace(b"unit_x\x00", b"unit_xx"), "NUL terminator"),
        (_joint().replace(b"\x02\x00\x00\x00\x9a", b"\xff\x00\x00\x00\x9a"), "elements"),
        (_joint(name=["unit_x", "unit_z"]), "need unit_x and unit_y"),
        (_joint(position=[0.1]), "1 positions"),
    ],
)
def test_malformed_messages_are_clear_errors(data: bytes, message: str) -> None:
    good = _joint()
    with pytest.raises(CdrError, match=message) as info:
        decode_joint_states([good, good, data], JOINTS, "/rig/joint_states")
    assert "/rig/joint_states, message 2" in str(info.value)


def test_a_few_layouts_interleaved(joint_bytes: list[bytes]) -> None:
    """Groups of one layout each, interleaved (the grouped path; the test above, with a layout
    per message, ends in the one-by-one path)."""
    rng = np.random.default_rng(12)
    joints = [joint_bytes[i] for i in rng.choice([0, 1, 4, 150, 151], 2000)]
    np.testing.assert_array_equal(decode_joint_states(joints, JOINTS), rclpy_joint_rows(joints))
