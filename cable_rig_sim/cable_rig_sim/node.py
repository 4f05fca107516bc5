"""ROS 2 adapter of the rig physics: node ``cable_rig_sim`` (entry script ``cable-rig-sim``).

Publishes rig/imu, rig/true_inclination, rig/joint_states, /diagnostics, the 3-D scene
(rig/scene, rig/transform, at ``scene_rate_hz``) and, with ``publish_clock``, /clock;
subscribes rig/position_commands; offers rig/reset (names relative to the node's
namespace, see ``leveling_common.interface``). All behaviour is in
``cable_rig_sim.physics``; this module only converts messages and parameters.

``advance(dt_s)`` is the one stepping method: the wall timer calls it at ``imu_rate_hz``
times ``real_time_factor``; with ``wall_timer:=false`` a test or runner calls it itself.

Commands are obeyed from one publisher at a time (``leveling_common.ownership``): the first
one heard, until it is silent for ``command_owner_timeout_s`` or sends an empty command
(release). Others are refused, counted, logged (throttled) and reported in /diagnostics.

Nothing slow runs on the stepping path: the wall timer has its own callback group, so with
the multi-threaded executor of ``main`` it keeps stepping while a parameter change is
validated or a reset rig is built. A payload change is built on a copy of the rig, which
then catches up with the steps taken meanwhile (same commands) and replaces the running
rig between two steps: the change takes effect at the time it was set.
"""

from __future__ import annotations

import copy
import sys
import threading
import time
from collections.abc import Collection
from typing import TYPE_CHECKING, Any

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import TransformStamped, Vector3Stamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.exceptions import ParameterException
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.timer import Timer
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from cable_rig_sim import ros_params
from cable_rig_sim.batch import compile_kernels
from cable_rig_sim.engines import DIFFERENCES, make_rig
from cable_rig_sim.pacing import PaceMeter, StepPacer
from cable_rig_sim.params import RigParams, StaticsError
from cable_rig_sim.ros_params import PAYLOAD_FIELDS, RIG_NAMES, RIG_SPECS, RigNodeConfig
from cable_rig_sim.scene_markers import SceneMarkers, body_transform
from leveling_common import interface as wire
from leveling_common import params as ros
from leveling_common.node_main import NodeSpec
from leveling_common.ownership import CommandOwnership
from leveling_common.sender import create_sender_subscription

if TYPE_CHECKING:
    from cable_rig_sim.engines import Rig

# The status name of a rig started without a namespace.
STATUS_NAME = wire.status_name(f"/{wire.RIG_NODE}", wire.RIG_STATUS)
_OK, _WARN, _ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR
# What building a rig can raise for parameters that pass RigParams: no CoG gives the
# initial tilt, the statics do not converge, or the statics table does not fit in memory.
_BUILD_ERRORS = (ValueError, StaticsError, MemoryError)


# The scene's publishers take no QoS event handlers: each would be one more entity in the
# wait set the executor rebuilds on every step, for a warning about a viewer's QoS.
_NO_EVENTS = PublisherEventCallbacks(use_default_callbacks=False)


def stamp_from_seconds(t_s: float) -> Time:
    """builtin_interfaces/Time from seconds, rounded to the nanosecond."""
    sec, nanosec = divmod(round(t_s * 1e9), 1_000_000_000)
    return Time(sec=int(sec), nanosec=int(nanosec))


class CableRigSimNode(Node):
    """Simulated cable-driven rig; ``advance`` steps it and publishes every output."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(wire.RIG_NODE, **kwargs)
        ros.declare(self, RigNodeConfig)
        ros.declare(self, RigParams, RIG_SPECS)
        self.config: RigNodeConfig = ros.read(self, RigNodeConfig)
        self._dt_s = 1.0 / self.config.imu_rate_hz
        self._lock = threading.RLock()  # the rig: stepped, commanded and replaced under it
        self._rig = self._build(ros_params.to_rig_params(self._values()), self.config.seed)
        self._catch_up: list[tuple[float, np.ndarray]] | None = None  # steps during a rebuild
        self._clock_offset_s = 0.0  # keeps /clock monotonic across rig/reset
        self._pending_reset: set[str] = set()
        self._counts = {"accepted": 0, "clamped": 0, "rejected": 0, "foreign": 0}
        self._steps = 0  # each published rig/imu, rig/true_inclination, joint_states, clock
        self._owner = CommandOwnership(self.config.command_owner_timeout_s)
        self._last_event = (_OK, "running")
        self._next_diag_s = 0.0
        self._next_scene_s = 0.0
        self._scene_markers = SceneMarkers()
        # One message object per topic, filled again at each step (a published message has
        # been serialised): building rclpy messages afresh is a good part of a step. The
        # frame and the names are set when they are (here, and on a parameter change).
        self._state_msgs = (Imu(), Vector3Stamped(), JointState())
        self._clock_msg = Clock()
        self._label_state_msgs()
        self.status_name = wire.status_name(self.get_fully_qualified_name(), wire.RIG_STATUS)

        self._imu_pub = self.create_publisher(Imu, wire.IMU, wire.STREAM_DEPTH)
        self._tilt_pub = self.create_publisher(
            Vector3Stamped, wire.TRUE_INCLINATION, wire.STREAM_DEPTH
        )
        self._joint_pub = self.create_publisher(JointState, wire.JOINT_STATES, wire.STREAM_DEPTH)
        self._diag_pub = self.create_publisher(DiagnosticArray, wire.DIAGNOSTICS, 10)
        self._scene_pubs = (
            (
                self.create_publisher(MarkerArray, wire.SCENE, 10, event_callbacks=_NO_EVENTS),
                self.create_publisher(
                    TransformStamped, wire.BODY_TRANSFORM, 10, event_callbacks=_NO_EVENTS
                ),
            )
            if self.config.scene_rate_hz > 0.0
            else None
        )
        self._clock_pub = (
            self.create_publisher(Clock, wire.CLOCK, wire.STREAM_DEPTH)
            if self.config.publish_clock
            else None
        )
        self._commands = create_sender_subscription(
            self, Float64MultiArray, wire.POSITION_COMMANDS, 10, self._on_command
        )
        self.create_service(Trigger, wire.RESET, self._on_reset)
        self._reset_name = wire.resolve(wire.RESET, self.get_namespace())
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self._stepping = MutuallyExclusiveCallbackGroup()
        self._pace = PaceMeter(self.config.real_time_factor)
        self._pacer = StepPacer(self.config.real_time_factor, self._dt_s)
        self._timer: Timer | None = None
        if self.config.wall_timer:
            self._start_timer()
        self.get_logger().info(
            f"rig ready on the {self.config.engine} engine "
            f"({DIFFERENCES[self.config.engine]}): modes {np.round(self._rig.mode_frequencies_hz, 3).tolist()} Hz, "
            f"rest tilt {np.round(np.degrees(self._rig.true_tilt_rad), 3).tolist()} deg"
        )

    # ------------------------------------------------------------------ public
    @property
    def rig(self) -> Rig:
        """The physics being simulated (read it, do not step it behind the node's back)."""
        return self._rig

    @property
    def sim_time_s(self) -> float:
        """Simulated time since start, monotonic across resets."""
        return self._clock_offset_s + self._rig.time_s

    @property
    def command_owner(self) -> bytes | None:
        """GID of the publisher whose commands are obeyed now (None: the next one heard)."""
        return self._owner.owner

    def advance(self, dt_s: float | None = None) -> None:
        """Step the physics by dt_s (default 1/imu_rate_hz) and publish every output."""
        dt_s = self._dt_s if dt_s is None else dt_s
        with self._lock:
            if self._catch_up is not None:
                self._catch_up.append((dt_s, self._rig.target_pos_m))
            self._rig.step(dt_s)
            self._steps += 1
            t_s = self.sim_time_s
            now = stamp_from_seconds(t_s) if self._clock_pub else self.get_clock().now().to_msg()
            if self._clock_pub is not None:
                self._clock_msg.clock = now
                self._clock_pub.publish(self._clock_msg)
            self._publish_state(now)
            if self._scene_pubs is not None and t_s >= self._next_scene_s - 1e-9:
                self._next_scene_s = t_s + 1.0 / self.config.scene_rate_hz
                self._publish_scene(now)
            if t_s >= self._next_diag_s - 1e-9:
                self._next_diag_s = t_s + float(self.get_parameter("diagnostics_period_s").value)
                self._publish_diagnostics()

    def destroy_node(self) -> None:
        # What it did, for an operator or a soak test to check the bag against.
        self.get_logger().info(
            f"stopping: {self._steps} steps published, {self.sim_time_s:.3f} s simulated, "
            f"{sum(self._counts.values())} commands received"
        )
        self.remove_waitable(self._commands)
        self._commands.destroy()
        super().destroy_node()

    # ------------------------------------------------------------------ outputs
    def _stamp(self) -> Time:
        if self._clock_pub is not None:
            return stamp_from_seconds(self.sim_time_s)
        return self.get_clock().now().to_msg()

    def _label_state_msgs(self) -> None:
        imu, tilt, joints = self._state_msgs
        imu.header.frame_id = tilt.header.frame_id = self.config.frame_id
        joints.name = list(self.config.joint_names)

    def _publish_state(self, stamp: Time) -> None:
        rig, (imu, tilt, joints) = self._rig, self._state_msgs
        imu.header.stamp = tilt.header.stamp = joints.header.stamp = stamp
        o = imu.orientation
        o.x, o.y, o.z, o.w = rig.orientation_xyzw.tolist()
        w = imu.angular_velocity
        w.x, w.y, w.z = rig.angular_velocity_rad_s.tolist()
        acc = imu.linear_acceleration
        acc.x, acc.y, acc.z = rig.specific_force_m_s2.tolist()
        self._imu_pub.publish(imu)
        tilt.vector.x, tilt.vector.y = rig.true_tilt_rad.tolist()
        self._tilt_pub.publish(tilt)
        joints.position = rig.unit_pos_m.tolist()
        joints.velocity = rig.unit_vel_m_s.tolist()
        self._joint_pub.publish(joints)

    def _publish_scene(self, stamp: Time) -> None:
        assert self._scene_pubs is not None
        scene = self._rig.scene()
        markers, transform = self._scene_pubs
        markers.publish(self._scene_markers(scene, stamp))
        transform.publish(body_transform(scene, stamp, self.config.frame_id))

    def _publish_diagnostics(self, level: int | None = None, message: str | None = None) -> None:
        with self._lock:
            rig, t_s = self._rig, self.sim_time_s
            if level is None:
                level, message = self._last_event
                self._last_event = (_OK, "running")  # an event is reported once, then cleared
            others = self._owner.competitors(t_s)
            if others and level == _OK:
                level = _WARN
                message = (
                    f"{others} other publisher(s) on {self._commands.topic_name}: "
                    f"{self._counts['foreign']} commands refused"
                )
            if self._pending_reset and level == _OK:
                level = _WARN
                message = f"changed {sorted(self._pending_reset)}: call {self._reset_name} to apply"
            pace = self._pace
            if pace.behind and level == _OK:
                level, message = _WARN, _behind_message(pace)
            values = {
                "sim_time_s": f"{t_s:.3f}",
                "unit_pos_m": _fmt(rig.unit_pos_m),
                "target_pos_m": _fmt(rig.target_pos_m),
                "true_tilt_deg": _fmt(np.degrees(rig.true_tilt_rad)),
                "payload_mass_kg": f"{rig.params.payload_mass_kg:g}",
                "cog_offset_m": _fmt(rig.cog_offset_m),
                "added_weights": str(len(rig.params.added_weights)),
                "mode_frequencies_hz": _fmt(rig.mode_frequencies_hz),
                "real_time_factor_requested": f"{pace.requested:g}",
                # Only the wall timer records a pace: a runner calling advance has none.
                "real_time_factor_achieved": (
                    "-" if pace.achieved is None else f"{pace.achieved:.3g}"
                ),
                **{f"commands_{k}": str(v) for k, v in self._counts.items()},
                "commands_malformed": str(self._commands.malformed),
                "command_publishers": str(self._commands.get_publisher_count()),
                "competing_publishers": str(others),
                "command_owner": self._owner.owner.hex() if self._owner.owner else "-",
            }
            stamp = self._stamp()
        status = DiagnosticStatus(
            level=level,
            name=self.status_name,
            message=message,
            hardware_id=wire.RIG_NODE,
            values=[KeyValue(key=k, value=v) for k, v in values.items()],
        )
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = stamp
        self._diag_pub.publish(msg)

    def _report(self, level: int, message: str) -> None:
        """Log an event and report it in /diagnostics right away."""
        # One call site per severity: rclpy refuses a severity change at one call site.
        if level == _OK:
            self.get_logger().info(message)
        elif level == _WARN:
            self.get_logger().warning(message)
        else:
            self.get_logger().error(message)
        self._last_event = (level, message)
        self._publish_diagnostics()

    # ------------------------------------------------------------------ inputs
    def _on_command(self, msg: Float64MultiArray, sender: bytes) -> None:
        requested = list(msg.data)
        with self._lock:
            t_s = self.sim_time_s
            if not requested:  # an empty command: its owner releases the topic
                if self._owner.release(sender):
                    self.get_logger().info("rig/position_commands released by their owner")
                return
            conflict_before = self._owner.competitors(t_s)
            if not self._owner.offer(sender, t_s):
                self._counts["foreign"] += 1
                self.get_logger().warning(
                    f"refusing rig/position_commands from {sender.hex()}: they belong to "
                    f"{self._owner.owner.hex() if self._owner.owner else '-'} "
                    f"({self._counts['foreign']} refused so far)",
                    throttle_duration_sec=1.0,
                )
                if not conflict_before:
                    self._publish_diagnostics()  # a new conflict is reported at once
                return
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
        try:
            new = self._build(ros_params.to_rig_params(self._values()), self._seed())
        except _BUILD_ERRORS as e:  # validated on set by the same build, so hardly ever
            with self._lock:
                self._clock_offset_s += self._rig.time_s
                self._rig.reset()
            response.success, response.message = False, f"kept the old rig: {_why(e)}"
            self._report(_WARN, f"{self._reset_name} failed, {response.message}")
            return response
        with self._lock:
            self._clock_offset_s += self._rig.time_s
            self._rig = new
            self._catch_up = None  # a payload rebuild in flight is for the old rig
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
        return ros.values(self, RIG_NAMES, changes)

    def _seed(self) -> int:
        return int(self.get_parameter("seed").value)

    def _build(self, params: RigParams, seed: int = 0) -> Rig:
        """A rig of these parameters on the node's engine with its lead-screw play."""
        backlash_mm = float(self.get_parameter("unit_backlash_mm").value)
        return make_rig(self.config.engine, params, seed, unit_backlash_mm=backlash_mm)

    def _validate_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Accept rig values only if the rig a reset builds, and a payload change, build."""
        changes = {p.name: p.value for p in params}
        try:
            ros.read(self, RigNodeConfig, changes)
        except (TypeError, ValueError) as e:
            return SetParametersResult(successful=False, reason=str(e))
        names = RIG_NAMES & changes.keys()
        if not names:
            return SetParametersResult(successful=True)
        try:
            new = ros_params.to_rig_params(self._values(changes))
        except ValueError as e:
            return SetParametersResult(successful=False, reason=str(e))
        candidates = [new]  # what rig/reset will build
        payload = _payload_changes(names, new)
        if payload:
            running = self._rig.payload_params(**payload)  # what set_payload builds now
            if running != new:
                candidates.append(running)
        for candidate in candidates:
            try:
                self._build(candidate)
            except _BUILD_ERRORS as e:
                values = ", ".join(f"{n}={changes[n]!r}" for n in sorted(names))
                reason = f"rejected {values}: the rig cannot be built: {_why(e)}"
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        names = {p.name for p in params}
        self.config = ros.read(self, RigNodeConfig)
        self._owner.timeout_s = self.config.command_owner_timeout_s
        with self._lock:  # not while the stepping thread fills them
            self._label_state_msgs()
        if names & set(PAYLOAD_FIELDS):
            self._change_payload(names)
        self._pending_reset |= (names & RIG_NAMES) - set(PAYLOAD_FIELDS)
        self._pending_reset |= names & {"seed", "unit_backlash_mm"}
        if "real_time_factor" in names and self._timer is not None:
            self.destroy_timer(self._timer)
            self._start_timer()

    def _change_payload(self, names: Collection[str]) -> None:
        """Build the new payload on a copy, off the stepping path, then swap it in."""
        new = ros_params.to_rig_params(self._values())
        changes = _payload_changes(names, new)
        with self._lock:
            candidate = copy.deepcopy(self._rig)
            self._catch_up = []
        try:
            candidate.set_payload(**changes)
            # Here, before the stepping thread can reach it: MuJoCo's statics work on the
            # rig's own MjData, and run on the live rig they raced the steps (make soak on
            # MuJoCo: no convergence, and the exception ended the node).
            rest_tilt_deg = np.degrees(candidate.rest_tilt_rad)
        except _BUILD_ERRORS as e:  # the same build passed validation, so hardly ever
            with self._lock:
                self._catch_up = None
            self._report(_ERROR, f"payload change failed, kept the old: {_why(e)}")
            return
        with self._lock:
            if self._catch_up is None:  # a reset replaced the rig meanwhile
                return
            for dt_s, target_m in self._catch_up:
                candidate.command(target_m)
                candidate.step(dt_s)
            caught_up = len(self._catch_up)
            self._catch_up = None
            self._rig = candidate
        self._report(
            _OK,
            f"payload changed: {new.payload_mass_kg:g} kg, CoG {_fmt(candidate.cog_offset_m)}"
            f" m, {len(new.added_weights)} added weights; new rest tilt "
            f"{_fmt(rest_tilt_deg)} deg (built beside "
            f"{caught_up} steps)",
        )

    def _start_timer(self) -> None:
        factor = float(self.get_parameter("real_time_factor").value)
        self._pace.restart(factor)
        self._pacer.restart(factor)
        self._timer = self.create_timer(
            self._pacer.period_s, self._on_timer, callback_group=self._stepping
        )

    def _on_timer(self) -> None:
        """The steps the wall clock owes (StepPacer), and the pace they keep: warned about
        once per PaceMeter window at most (the logger's own throttle is slow to ask)."""
        for _ in range(self._pacer.due(time.monotonic())):
            self.advance()
        if self._pace.record(time.monotonic(), self.sim_time_s) and self._pace.behind:
            self.get_logger().warning(_behind_message(self._pace), throttle_duration_sec=10.0)


def _payload_changes(names: Collection[str], new: RigParams) -> dict[str, Any]:
    """set_payload arguments for the changed payload parameters ``names`` of ``new``.

    Only what changed: a new mass or weight must not re-solve an initial-tilt CoG. A change
    of ``cog_offset_m`` or ``initial_tilt_deg`` passes both, so the CoG becomes what a reset
    builds: ``initial_tilt_deg``, when set, overrides the x, y of ``cog_offset_m``.
    """
    changed = {n: getattr(new, n) for n in PAYLOAD_FIELDS if n in names}
    if changed.keys() & {"cog_offset_m", "initial_tilt_deg"}:
        changed["cog_offset_m"] = new.cog_offset_m
        changed["initial_tilt_deg"] = new.initial_tilt_deg
    return changed


def _behind_message(pace: PaceMeter) -> str:
    return (
        f"real-time factor {pace.achieved:.3g}, asked for {pace.requested:g}: "
        "this machine cannot step the rig faster"
    )


def _why(error: Exception) -> str:
    """The error's message, or its type when it has none (a bare MemoryError)."""
    return str(error) or type(error).__name__


def _fmt(values: Any) -> str:
    return "[" + ", ".join(f"{float(v):.6g}" for v in values) + "]"


def _executor() -> MultiThreadedExecutor:
    """Two threads: the wall timer steps while parameter changes and resets are worked out;
    a 1 ms interpreter switch interval (5 ms by default) lets the timer thread in quickly
    while the other one computes."""
    sys.setswitchinterval(0.001)
    return MultiThreadedExecutor(num_threads=2)


# Started by ``cable-rig-sim`` (cable_rig_sim.main): a bad parameter is one line and exit 2.
# The plant's kernels are loaded from numba's cache before rclpy starts (about 0.3 s): a
# signal then still ends the process at once, where during the node's build it would wait.
NODE_SPEC = NodeSpec(
    CableRigSimNode,
    (*_BUILD_ERRORS, TypeError, ParameterException),
    _executor,
    prepare=compile_kernels,
)
