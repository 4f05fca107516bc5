"""The wire contract of the three nodes: names, joint names and message layouts (pure).

Topic and service names are relative, so a namespace (``-r __ns:=/cellA``) moves a whole
node set; a name that belongs to one node is private (``~/``). Without a namespace every
name resolves as architecture.md states (``resolve`` gives the resolved form, which is what
a bag records). ``/diagnostics`` and ``/clock`` stay absolute, as ROS convention has it: a
set that runs on its own simulated clock remaps ``/clock`` on each of its nodes.

Message classes are imported for building and reading; nothing here needs rclpy.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

# Topics (relative to the node's namespace).
# Keep-last depth of the reliable streams (rig state, clock, commands, output). A reliable
# writer re-sends a reader that fell behind only what its history still holds, so a
# recorder kept from a core for longer than depth / (rate x real-time factor) loses the
# rest: 5000 is 50 s of a 100 Hz topic at real time, 10 s at 5x. Measured (docs/soak.md):
# a recorder stopped for 3 s at 5x lost a second of each rig topic with 1000, nothing with
# 5000 (and a subscription as deep: bag-record's default).
STREAM_DEPTH = 5000

IMU = "rig/imu"
TRUE_INCLINATION = "rig/true_inclination"
JOINT_STATES = "rig/joint_states"
POSITION_COMMANDS = "rig/position_commands"
INCLINATION = "rig/inclination"
OUTPUT = "leveling/output"
# The rig drawn in 3-D (visualization_msgs/MarkerArray, world frame) and world -> body frame.
SCENE = "rig/scene"
BODY_TRANSFORM = "rig/transform"
# Services: the rig's reset is named for the rig, not for the node that simulates it (a real
# rig's driver offers the same name); enabling is the controller node's own.
RESET = "rig/reset"
ENABLE = "~/enable"
# Absolute by convention.
DIAGNOSTICS = "/diagnostics"
CLOCK = "/clock"

# Node names (the executables' defaults).
RIG_NODE = "cable_rig_sim"
SENSOR_NODE = "angle_sensor_sim"
CONTROLLER_NODE = "leveling_controller"

# The two linear units, in the order of every command and position array.
JOINT_NAMES = ("unit_x", "unit_y")

# /leveling/output: the network's change and its type-reduced interval, m.
OUTPUT_LABELS = ("u_x_m", "u_y_m", "u_x_lower_m", "u_x_upper_m", "u_y_lower_m", "u_y_upper_m")

# What the controller's /diagnostics status reports on (after the node's name).
CONTROLLER_STATUS = "leveling"
RIG_STATUS = "rig"
SENSOR_STATUS = "inclinometer"


def resolve(name: str, namespace: str = "/", node: str = "") -> str:
    """The fully qualified name of ``name`` for a node ``node`` in ``namespace``.

    As rcl expands names without remapping: ``/x`` stays, ``~/x`` is under the node's
    fully qualified name, anything else under the namespace.
    """
    ns = namespace.rstrip("/")
    if name.startswith("/"):
        return name
    if name.startswith("~"):
        return f"{ns}/{node}{name[1:]}"
    return f"{ns}/{name}"


def status_name(node_fqn: str, what: str) -> str:
    """/diagnostics status name: the node's fully qualified name, then what it reports on."""
    return f"{node_fqn}: {what}"


def status_subject(name: str) -> str:
    """What a status reports on (``leveling`` of ``/cellA/leveling_controller: leveling``).

    Also reads recordings made before names carried the namespace
    (``leveling_controller: leveling``).
    """
    return name.rpartition(": ")[2]


def joint_positions(
    names: Sequence[str], positions: Sequence[float], joints: Sequence[str] = JOINT_NAMES
) -> tuple[float, ...] | None:
    """Positions of ``joints`` (m) from a JointState's names and positions.

    None when a joint is missing or a position is not finite: a receiver ignores the message.
    Plain Python, no numpy: a controller runs it on every joint state (100 Hz).
    """
    names = list(names)
    try:
        pos = tuple(float(positions[names.index(j)]) for j in joints)
    except (ValueError, IndexError, TypeError):
        return None
    return pos if all(math.isfinite(v) for v in pos) else None


def output_values_m(
    u_mm: Sequence[float] | np.ndarray,
    lower_mm: Sequence[float] | np.ndarray,
    upper_mm: Sequence[float] | np.ndarray,
) -> np.ndarray:
    """The six /leveling/output values in the order of ``OUTPUT_LABELS``, m."""
    u_mm_ = [u_mm[0], u_mm[1], lower_mm[0], upper_mm[0], lower_mm[1], upper_mm[1]]
    return np.asarray(u_mm_, dtype=float) * 1e-3


def output_message(values_m: np.ndarray) -> Float64MultiArray:
    """/leveling/output with its layout labelled: one dimension, its label lists the fields."""
    msg = Float64MultiArray(data=[float(v) for v in values_m])
    label = ",".join(OUTPUT_LABELS)
    msg.layout.dim = [MultiArrayDimension(label=label, size=len(OUTPUT_LABELS), stride=6)]
    return msg


def output_labels(msg: Float64MultiArray) -> tuple[str, ...]:
    """The field names a /leveling/output message carries (empty for unlabelled ones)."""
    return tuple(msg.layout.dim[0].label.split(",")) if msg.layout.dim else ()


# ROS domain ids for runs that must not meet other ROS traffic on the host (demo, process
# tests). Fast DDS listens on 7400 + 250 * id (+ a few): from 215 up that stays above
# Linux's default ephemeral port range (32768-60999), where an outgoing connection could
# already hold the port; 232 is the highest id. 0-101 stay free for everyone else.
ISOLATED_DOMAIN_IDS = range(215, 233)
