"""The diagonal tilt from any IMU, read as the rig's accelerometer inclinometers read it.

An IMU driver publishes sensor_msgs/Imu (REP-145): ``linear_acceleration`` is the specific
force in the IMU's own frame, m/s^2, about +9.81 along its up axis at rest. The controller's
input is the tilt about the worktable's two diagonals, [theta_x, theta_y] =
[asin(e2 . f / g), asin(e1 . f / g)] with f in the table's frame (x along the length, y
along the width, z up) and e1 = (a, b, 0) / d, e2 = (-a, b, 0) / d the diagonals of a table
of half length a and half width b: the same physics as an accelerometer inclinometer, so
any acceleration of the mount reads as tilt, and the controller's averaging and spike
limits treat it as they treat the inclinometers' samples. The IMU may sit rotated on the
table: ``mount_rpy_deg`` is its frame's orientation in the table's frame (roll, pitch, yaw
about the fixed x, y, z axes, REP-103), and a wrongly declared mount levels the IMU, not
the table, as a misaligned inclinometer would.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["ImuMount", "ImuTilt", "rotation_rpy"]

MAX_MOUNT_DEG = 180.0


def rotation_rpy(rpy_rad: Sequence[float] | np.ndarray) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll): maps a vector in the rotated frame to the fixed one."""
    r, p, y = (float(v) for v in rpy_rad)
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


@dataclass(frozen=True)
class ImuMount:
    """Where the IMU sits: its frame's orientation on the table, and the table's diagonals."""

    rpy_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    table_half_size_m: tuple[float, float] = (0.5, 0.3)  # half length (x), half width (y)
    gravity_m_s2: float = 9.81

    def __post_init__(self) -> None:
        rpy = tuple(self.rpy_deg)
        if len(rpy) != 3 or not all(math.isfinite(v) and abs(v) <= MAX_MOUNT_DEG for v in rpy):
            raise ValueError(
                f"imu_mount_rpy_deg must be [roll, pitch, yaw], each finite within "
                f"+-{MAX_MOUNT_DEG:g} deg, got {list(rpy)}"
            )
        half = tuple(self.table_half_size_m)
        if len(half) != 2 or not all(math.isfinite(v) and v > 0.0 for v in half):
            raise ValueError(
                f"table_half_size_m must be [half length, half width] > 0, got {list(half)}"
            )
        if not (math.isfinite(self.gravity_m_s2) and self.gravity_m_s2 > 0.0):
            raise ValueError(f"gravity_m_s2 must be > 0, got {self.gravity_m_s2}")


class ImuTilt:
    """[theta_x, theta_y] in deg from an IMU's specific force (its frame, m/s^2)."""

    def __init__(self, mount: ImuMount) -> None:
        a, b = mount.table_half_size_m
        d = math.hypot(a, b)
        diagonals = np.array([[-a / d, b / d, 0.0], [a / d, b / d, 0.0]])  # e2, e1: theta_x, y
        # e . (R f_imu) = (R^T e) . f_imu: the diagonals seen in the IMU's frame, over g.
        mount_to_table = rotation_rpy(np.radians(mount.rpy_deg))
        self._axes_per_g = diagonals @ mount_to_table / mount.gravity_m_s2

    def angles_deg(self, specific_force_m_s2: Sequence[float]) -> np.ndarray | None:
        """The tilt the inclinometers would read; None for anything but 3 finite values."""
        f = np.asarray(specific_force_m_s2, dtype=float)
        if f.shape != (3,) or not np.all(np.isfinite(f)):
            return None
        sines = np.clip(self._axes_per_g @ f, -1.0, 1.0)
        theta_deg: np.ndarray = np.degrees(np.arcsin(sines))
        return theta_deg
