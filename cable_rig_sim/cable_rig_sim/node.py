"""ROS 2 adapter of the rig physics: node ``cable_rig_sim`` (entry script ``cable-rig-sim``).

Publishes /rig/imu, /rig/true_inclination, /rig/joint_states, /diagnostics and optionally
/clock; subscribes /rig/position_commands; offers /rig/reset. All behaviour is in
``cable_rig_sim.physics``; this module only converts messages and parameters.

``advance(dt_s)`` is the one stepping method: the wall timer calls it at ``imu_rate_hz``
times ``real_time_factor``; with ``wall_timer:=false`` a test or runner calls it itself.
"""

from __future__ import annotations

import sys
from collections.abc import Collection
from typing import Any

import numpy as np
import rclpy
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Vector3Stamped
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from cable_rig_sim import ros_params
from cable_rig_sim.params import RigParams
from cable_rig_sim.physics import CableRig
from cable_rig_sim.statics import StaticsError

STATUS_NAME = "cable_rig_sim: rig"
_OK, _WARN = DiagnosticStatus.OK, DiagnosticStatus.WARN
_RIG_NAMES = frozenset(name for name, _, _ in ros_params.declarations())
# What building a rig can raise for parameters that pass RigParams: no CoG gives the
# initial tilt, the statics do not converge, or the statics table does not fit in memory.
_BUILD_ERRORS = (ValueError, StaticsError, MemoryError)


def stamp_from_seconds(t_s: float) -> Time:
    """builtin_interfaces/Time from seconds, rounded to the nanosecond."""
    sec, nanosec = divmod(round(t_s * 1e9), 1_000_000_000)
    return Time(sec=int(sec), nanosec=int(nanosec))


class CableRigSimNode(Node):
    """Simulated cable-driven rig; ``advance`` steps it and publishes every output."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("cable_rig_sim", **kwargs)
        for name, default, desc in ros_params.declarations():
            self.declare_parameter(name, default, desc)
        self.declare_parameter(
            "imu_rate_hz",
            100.0,
            ParameterDescriptor(
                description="rate of /rig/imu and of the physics steps, Hz (simulated time)",
                read_only=True,
                floating_point_range=[FloatingPointRange(from_value=1.0, to_value=2000.0)],
            ),
        )
        self.declare_parameter(
            "real_time_factor",
            1.0,
            ParameterDescriptor(
                description="simulated seconds per wall second of the wall timer",
                floating_point_range=[FloatingPointRange(from_value=0.01, to_value=100.0)],
            ),
        )
        self.declare_parameter(
            "publish_clock",
            False,
            ParameterDescriptor(
                description="publish simulated time on /clock and stamp messages with it",
                read_only=True,
            ),
        )
        self.declare_parameter(
            "wall_timer",
            True,
            ParameterDescriptor(
                description="step on a wall timer; false: the owner calls advance(dt_s)",
                read_only=True,
            ),
        )
        self.declare_parameter(
            "seed",
            0,
            ParameterDescriptor(
                description="random seed of the rig (gusts); applied at /rig/reset",
                integer_range=[IntegerRange(from_value=0, to_value=2**31 - 1)],
            ),
        )
        self.declare_parameter(
            "frame_id", "payload", ParameterDescriptor(description="frame of /rig/imu")
        )
        self.declare_parameter(
            "diagnostics_period_s",
            1.0,
            ParameterDescriptor(
                description="period of /diagnostics reports, simulated s",
                floating_point_range=[FloatingPointRange(from_value=0.01, to_value=60.0)],
            ),
        )
        self._dt_s = 1.0 / float(self.get_parameter("imu_rate_hz").value)
        self._publish_clock = bool(self.get_parameter("publish_clock").value)
        self._frame_id = str(self.get_parameter("frame_id").value)
        self._rig = CableRig(ros_params.to_rig_params(self._values()), self._seed())
        self._clock_offset_s = 0.0  # keeps /clock monotonic across /rig/reset
        self._pending_reset: set[str] = set()
        self._counts = {"accepted": 0, "clamped": 0, "rejected": 0}
        self._last_event = (_OK, "running")
        self._next_diag_s = 0.0

        self._imu_pub = self.create_publisher(Imu, "/rig/imu", 10)
        self._tilt_pub = self.create_publisher(Vector3Stamped, "/rig/true_inclination", 10)
        self._joint_pub = self.create_publisher(JointState, "/rig/joint_states", 10)
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._clock_pub = self.create_publisher(Clock, "/clock", 10)
        self.create_subscription(Float64MultiArray, "/rig/position_commands", self._on_command, 10)
        self.create_service(Trigger, "/rig/reset", self._on_reset)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self._timer = None
        if bool(self.get_parameter("wall_timer").value):
            self._start_timer()
        self.get_logger().info(
            f"rig ready: modes {np.round(self._rig.mode_frequencies_hz, 3).tolist()} Hz, "
            f"rest tilt {np.round(np.degrees(self._rig.true_tilt_rad), 3).tolist()} deg"
        )

    # ------------------------------------------------------------------ public
    @property
    def rig(self) -> CableRig:
        """The physics being simulated (read it, do not step it behind the node's back)."""
        return self._rig

    @property
    def sim_time_s(self) -> float:
        """Simulated time since start, monotonic across resets."""
        return self._clock_offset_s + self._rig.time_s

    def advance(self, dt_s: float | None = None) -> None:
        """Step the physics by dt_s (default 1/imu_rate_hz) and publish every output."""
        self._rig.step(self._dt_s if dt_s is None else dt_s)
        t_s = self.sim_time_s
        stamp = stamp_from_seconds(t_s) if self._publish_clock else self.get_clock().now().to_msg()
        if self._publish_clock:
            self._clock_pub.publish(Clock(clock=stamp))
        self._publish_state(stamp)
        if t_s >= self._next_diag_s - 1e-9:
            self._next_diag_s = t_s + float(self.get_parameter("diagnostics_period_s").value)
            self._publish_diagnostics()

    # ------------------------------------------------------------------ outputs
    def _publish_state(self, stamp: Time) -> None:
        rig = self._rig
        imu = Imu()
        imu.header.stamp, imu.header.frame_id = stamp, self._frame_id
        q = rig.orientation_xyzw
        imu.orientation.x, imu.orientation.y, imu.orientation.z, imu.orientation.w = q.tolist()
        w = rig.angular_velocity_rad_s
        imu.angular_velocity.x, imu.angular_velocity.y, imu.angular_velocity.z = w.tolist()
        f = rig.specific_force_m_s2
        acc = imu.linear_acceleration
        acc.x, acc.y, acc.z = f.tolist()
        self._imu_pub.publish(imu)
        tilt = Vector3Stamped()
        tilt.header.stamp, tilt.header.frame_id = stamp, self._frame_id
        tilt.vector.x, tilt.vector.y = rig.true_tilt_rad.tolist()
        self._tilt_pub.publish(tilt)
        joints = JointState()
        joints.header.stamp = stamp
        joints.name = ["unit_x", "unit_y"]
        joints.position = rig.unit_pos_m.tolist()
        joints.velocity = rig.unit_vel_m_s.tolist()
        self._joint_pub.publish(joints)

    def _publish_diagnostics(self, level: int | None = None, message: str | None = None) -> None:
        rig = self._rig
        if level is None:
            level, message = self._last_event
            self._last_event = (_OK, "running")  # an event is reported once, then cleared
        if self._pending_reset and level == _OK:
            level = _WARN
            message = f"changed {sorted(self._pending_reset)}: call /rig/reset to apply"
        tilt_deg = np.degrees(rig.true_tilt_rad)
        values = {
            "sim_time_s": f"{self.sim_time_s:.3f}",
            "unit_pos_m": _fmt(rig.unit_pos_m),
            "target_pos_m": _fmt(rig.target_pos_m),
            "true_tilt_deg": _fmt(tilt_deg),
            "payload_mass_kg": f"{rig.params.payload_mass_kg:g}",
            "cog_offset_m": _fmt(rig.cog_offset_m),
            "added_weights": str(len(rig.params.added_weights)),
            "mode_frequencies_hz": _fmt(rig.mode_frequencies_hz),
            **{f"commands_{k}": str(v) for k, v in self._counts.items()},
        }
        status = DiagnosticStatus(
            level=level,
            name=STATUS_NAME,
            message=message,
            hardware_id="cable_rig_sim",
            values=[KeyValue(key=k, value=v) for k, v in values.items()],
        )
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = (
            stamp_from_seconds(self.sim_time_s)
            if self._publish_clock
            else self.get_clock().now().to_msg()
        )
        self._diag_pub.publish(msg)

    def _report(self, level: int, message: str) -> None:
        """Log an event and report it in /diagnostics right away."""
        log = self.get_logger()
        (log.warning if level != _OK else log.info)(message)
        self._last_event = (level, message)
        self._publish_diagnostics()

    # ------------------------------------------------------------------ inputs
    def _on_command(self, msg: Float64MultiArray) -> None:
        requested = list(msg.data)
        try:
            accepted = self._rig.command(requested)
        except ValueError as e:
            self._counts["rejected"] += 1
            self._report(_WARN, f"command rejected: {e}")
            return
        if np.array_equal(accepted, requested):
            self._counts["accepted"] += 1
            return
        self._counts["clamped"] += 1
        stroke = self._rig.params.unit_stroke_m
        self._report(
            _WARN,
            f"command clamped to the stroke +-{stroke} m: requested {_fmt(requested)}, "
            f"accepted {_fmt(accepted)}",
        )

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        del request
        self._clock_offset_s += self._rig.time_s
        try:
            self._rig = CableRig(ros_params.to_rig_params(self._values()), self._seed())
        except _BUILD_ERRORS as e:  # validated on set by the same build, so hardly ever
            self._rig.reset()
            response.success, response.message = False, f"kept the old rig: {_why(e)}"
            self._report(_WARN, f"/rig/reset failed, {response.message}")
            return response
        applied = sorted(self._pending_reset)
        self._pending_reset.clear()
        response.success = True
        response.message = f"rig reset at sim time {self.sim_time_s:.3f} s" + (
            f", applied {applied}" if applied else ""
        )
        self._report(_OK, response.message)
        return response

    # ------------------------------------------------------------------ parameters
    def _values(self, changes: dict[str, Any] | None = None) -> dict[str, Any]:
        values = {n: self.get_parameter(n).value for n in _RIG_NAMES}
        values.update(changes or {})
        return values

    def _seed(self) -> int:
        return int(self.get_parameter("seed").value)

    def _validate_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Accept rig values only if the rig a reset builds, and a payload change, build."""
        changes = {p.name: p.value for p in params}
        names = _RIG_NAMES & changes.keys()
        if not names:
            return SetParametersResult(successful=True)
        try:
            new = ros_params.to_rig_params(self._values(changes))
        except ValueError as e:
            return SetParametersResult(successful=False, reason=str(e))
        candidates = [new]  # what /rig/reset will build
        payload = _payload_changes(names, new)
        if payload:
            running = self._rig.payload_params(**payload)  # what set_payload builds now
            if running != new:
                candidates.append(running)
        for candidate in candidates:
            try:
                CableRig(candidate)
            except _BUILD_ERRORS as e:
                values = ", ".join(f"{n}={changes[n]!r}" for n in sorted(names))
                reason = f"rejected {values}: the rig cannot be built: {_why(e)}"
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        names = {p.name for p in params}
        if names & set(ros_params.PAYLOAD_FIELDS):
            new = ros_params.to_rig_params(self._values())
            try:
                self._rig.set_payload(**_payload_changes(names, new))
            except _BUILD_ERRORS as e:  # the same build passed validation, so hardly ever
                self._report(
                    DiagnosticStatus.ERROR, f"payload change failed, kept the old: {_why(e)}"
                )
                return
            self._report(
                _OK,
                f"payload changed: {new.payload_mass_kg:g} kg, CoG {_fmt(self._rig.cog_offset_m)}"
                f" m, {len(new.added_weights)} added weights; new rest tilt "
                f"{_fmt(np.degrees(self._rig.rest_tilt_rad))} deg",
            )
        self._pending_reset |= (names & _RIG_NAMES) - set(ros_params.PAYLOAD_FIELDS)
        self._pending_reset |= names & {"seed"}
        if "real_time_factor" in names and self._timer is not None:
            self.destroy_timer(self._timer)
            self._start_timer()

    def _start_timer(self) -> None:
        rtf = float(self.get_parameter("real_time_factor").value)
        self._timer = self.create_timer(self._dt_s / rtf, self.advance)


def _payload_changes(names: Collection[str], new: RigParams) -> dict[str, Any]:
    """set_payload arguments for the changed payload parameters ``names`` of ``new``.

    Only what changed: a new mass or weight must not re-solve an initial-tilt CoG. A change
    of ``cog_offset_m`` or ``initial_tilt_deg`` passes both, so the CoG becomes what a reset
    builds: ``initial_tilt_deg``, when set, overrides the x, y of ``cog_offset_m``.
    """
    changed = {n: getattr(new, n) for n in ros_params.PAYLOAD_FIELDS if n in names}
    if changed.keys() & {"cog_offset_m", "initial_tilt_deg"}:
        changed["cog_offset_m"] = new.cog_offset_m
        changed["initial_tilt_deg"] = new.initial_tilt_deg
    return changed


def _why(error: Exception) -> str:
    """The error's message, or its type when it has none (a bare MemoryError)."""
    return str(error) or type(error).__name__


def _fmt(values: Any) -> str:
    return "[" + ", ".join(f"{float(v):.6g}" for v in values) + "]"


def main(args: list[str] | None = None) -> None:
    """Entry point of ``cable-rig-sim``; standard ``--ros-args`` are honoured.

    Exits with code 2 and a one-line reason on stderr when a parameter is bad.
    """
    try:
        rclpy.init(args=args)
    except Exception as error:  # rcl's own error type is private: bad --ros-args
        print(f"cable_rig_sim: cannot start: {error}".splitlines()[0], file=sys.stderr)
        sys.exit(2)
    node = None
    try:
        try:
            node = CableRigSimNode()
        except (*_BUILD_ERRORS, ParameterException) as error:
            print(f"cable_rig_sim: {_why(error)}".splitlines()[0], file=sys.stderr)
            sys.exit(2)
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
