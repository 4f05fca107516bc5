"""ROS 2 adapter of the levelling policy: node ``leveling_controller`` (``leveling-controller``).

Subscribes rig/inclination (sensor-data QoS, rad), or with ``input:=imu`` any IMU's
sensor_msgs/Imu on rig/imu (`imu_input`: the tilt from its specific force), and
rig/joint_states; publishes
rig/position_commands (absolute targets, m), leveling/output (the network's change and its
interval, m, labelled in ``layout.dim``) and /diagnostics; offers ``~/enable``
(std_srvs/SetBool). Names are relative (``leveling_common.interface``): without a
namespace they resolve to /rig/..., /leveling/output and /leveling_controller/enable.
All behaviour is in ``leveling_controller.policy``: this module converts units (rad -> deg
in, mm -> m out) and messages, once, and steps the policy on every angle sample (it
decides on a sample at once, one per period on average) and on a timer at ``rate_hz``.

With ``use_sim_time`` the timer and the sample clock follow /clock. A missing or invalid
model file, or one whose gains are implausible for the rig, ends the process at start-up
with a one-line reason and exit code 2. More than one publisher on the inclination topic
is reported (diagnostics WARN, a throttled log line): a second source of angles is either
a mistake or an attack, and the controller cannot tell which samples are true.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, cast

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Vector3Stamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.exceptions import ParameterException
from rclpy.lifecycle import (
    LifecycleNode,
    LifecyclePublisher,
    LifecycleState,
    TransitionCallbackReturn,
)
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool

from leveling_common import interface as wire
from leveling_common import params as ros
from leveling_common.node_main import NodeSpec, events_executor
from leveling_common.validation import distinct_names, non_negative_finite, positive_finite
from leveling_controller.imu_input import ImuMount, ImuTilt
from leveling_controller.policy import (
    NETWORKS,
    Decision,
    Keepalive,
    LevelingPolicy,
    PolicyConfig,
    State,
    check_model_gains,
    load_inverse_model,
    model_source,
)
from t2fnn_core import ModelFileError

INPUTS = ("angles", "imu")  # where the tilt comes from: the inclinometers, or an IMU
RELEASES = ("empty_command", "none")
# The status name of a controller started without a namespace.
STATUS_NAME = wire.status_name(f"/{wire.CONTROLLER_NODE}", wire.CONTROLLER_STATUS)
_LEVELS = {
    State.LEVELING: DiagnosticStatus.OK,
    State.LEVEL: DiagnosticStatus.OK,
    State.HOLD: DiagnosticStatus.WARN,
    State.DISABLED: DiagnosticStatus.WARN,
    State.FAULT: DiagnosticStatus.ERROR,
}
# Tuning parameters: one per PolicyConfig field, settable at run time, validated together.
# PolicyConfig is pure (no ROS), so its specs are this table.
TUNING = {
    "step_fraction": ros.Param(
        "fraction of the network's change commanded ahead of the units", (1e-3, 1.0)
    ),
    "filter_window_s": ros.Param("moving-average window over the angle samples, s", (0.01, 10.0)),
    "warmup_s": ros.Param(
        "samples needed (s) before the first decision after start or HOLD", (1e-3, 10.0)
    ),
    "level_enter_deg": ros.Param(
        "LEVEL when the averaged |theta| is below this on both axes", (1e-3, 6.0)
    ),
    "level_exit_deg": ros.Param(
        "back to LEVELING when the averaged |theta| exceeds this", (1e-3, 6.0)
    ),
    "fault_limit_deg": ros.Param(
        "FAULT when the averaged |theta| exceeds this (network universe)", (0.1, 30.0)
    ),
    "spike_limit_deg": ros.Param("FAULT at once on a single sample beyond this", (0.1, 90.0)),
    "sample_timeout_s": ros.Param(
        "HOLD when no angle sample arrived for this long, s", (0.01, 60.0)
    ),
    "unit_stroke_m": ros.Param("targets are clipped to +- this, m", (1e-3, 1.0)),
}


@dataclass(frozen=True)
class ControllerNodeConfig:
    """The node's own settings (the policy's tuning is PolicyConfig)."""

    model_path: str = field(
        default="",
        metadata=ros.param(
            "model file (JSON); empty: the shipped trained model, else the paper preset",
            read_only=True,
        ),
    )
    network: str = field(
        default="t2fnn",
        metadata=ros.param(f"which network runs: {' or '.join(NETWORKS)}", read_only=True),
    )
    rate_hz: float = field(
        default=50.0,
        metadata=ros.param(
            "control rate, Hz: an angle sample is decided on as it arrives, one per "
            "period on average; the timer at this rate handles stale samples and stops",
            (1.0, 1000.0),
            read_only=True,
        ),
    )
    enabled: bool = field(
        default=True,
        metadata=ros.param(
            "levelling enabled when first activated (then ~/enable decides)", read_only=True
        ),
    )
    autostart: bool = field(
        default=True,
        metadata=ros.param(
            "configure and activate on start-up (false: a managed node that waits for "
            "`ros2 lifecycle set`, e.g. from a lifecycle manager)",
            read_only=True,
        ),
    )
    joint_timeout_s: float = field(
        default=0.5,
        metadata=ros.param(
            "unit positions older than this count as missing (HOLD), s; their age counts "
            "from the first tick after they arrive",
            (0.01, 60.0),
        ),
    )
    diagnostics_period_s: float = field(
        default=1.0,
        metadata=ros.param(
            "period of /diagnostics reports (also sent at once on a state change), s",
            (0.01, 60.0),
        ),
    )
    joint_names: tuple[str, ...] = field(
        default=wire.JOINT_NAMES,
        metadata=ros.param("names of the two units in rig/joint_states: [x, y]", read_only=True),
    )
    command_joints: tuple[str, ...] = field(
        default=(),
        metadata=ros.param(
            "the order of the values in a command, as joint names: a ros2_control forward "
            "command controller's configured joints; empty: [x, y] of joint_names",
            type=Parameter.Type.STRING_ARRAY,
        ),
    )
    command_keepalive_s: float = field(
        default=0.5,
        metadata=ros.param(
            "re-send the last target after this long without a command, s (0: never, for a "
            "ros2_control controller, which holds the last one): the simulated rig keeps "
            "commands of one publisher until it is silent for its command_owner_timeout_s",
            (0.0, 60.0),
        ),
    )
    release: str = field(
        default="empty_command",
        metadata=ros.param(
            "how the controller lets go when disabled or stopped: empty_command (an empty "
            "command, the simulated rig's release) or none (ros2_control: it rejects one)",
            read_only=True,
        ),
    )
    input: str = field(
        default="angles",
        metadata=ros.param(
            "angles: rig/inclination (Vector3Stamped, rad, e.g. angle_sensor_sim); imu: "
            "sensor_msgs/Imu on rig/imu, the tilt from its linear_acceleration",
            read_only=True,
        ),
    )
    imu_mount_rpy_deg: tuple[float, ...] = field(
        default=(0.0, 0.0, 0.0),
        metadata=ros.param(
            "with input imu: the IMU frame's orientation on the table, [roll, pitch, yaw] "
            "about the table's fixed x, y, z axes, deg",
            read_only=True,
        ),
    )
    table_half_size_m: tuple[float, ...] = field(
        default=(0.5, 0.3),
        metadata=ros.param(
            "with input imu: the worktable's half length (x) and half width (y), whose "
            "diagonals the tilt is about, m",
            read_only=True,
        ),
    )
    max_model_gain_mm_per_deg: float = field(
        default=100.0,
        metadata=ros.param(
            "a model changing the units by more than this per deg of tilt anywhere in its "
            "universe is refused at start-up (trained and paper models: 13 to 16), mm/deg",
            (1.0, 1e4),
            read_only=True,
        ),
    )

    def __post_init__(self) -> None:
        positive_finite(self, "rate_hz", "joint_timeout_s", "diagnostics_period_s")
        positive_finite(self, "max_model_gain_mm_per_deg")
        non_negative_finite(self, "command_keepalive_s")  # 0: never re-send
        for name, choices in (("network", NETWORKS), ("input", INPUTS), ("release", RELEASES)):
            if getattr(self, name) not in choices:
                raise ValueError(
                    f"parameter {name} must be one of {', '.join(choices)}, "
                    f"got {getattr(self, name)!r}"
                )
        distinct_names(self, "joint_names", 2)
        if self.command_joints and sorted(self.command_joints) != sorted(self.joint_names):
            raise ValueError(
                f"parameter command_joints must order the joint_names {list(self.joint_names)}, "
                f"got {list(self.command_joints)}"
            )
        self.imu_mount()  # checks the mount and the table

    def command_index(self) -> list[int]:
        """Where each of [x, y] goes in a command (a forward controller's joint order)."""
        order = list(self.command_joints or self.joint_names)
        return [order.index(name) for name in self.joint_names]

    def imu_mount(self) -> ImuMount:
        """The IMU's mount on the table (ImuMount checks the lengths and values)."""
        return ImuMount(
            rpy_deg=cast("tuple[float, float, float]", tuple(self.imu_mount_rpy_deg)),
            table_half_size_m=cast("tuple[float, float]", tuple(self.table_half_size_m)),
        )


class LevelingControllerNode(LifecycleNode):
    """Runs the T2FNN (or T1FNN) inverse controller in closed loop with the rig.

    A managed node: configure reads the parameters, loads and checks the model and creates
    the endpoints; activate starts levelling (a fresh policy, the operator's enable kept);
    deactivate stops the units where they are and lets go of the rig; cleanup removes the
    endpoints; shutdown does what deactivate and cleanup do; an exception in a transition
    lets go of the rig and returns to unconfigured (on_error). With ``autostart`` (the
    default) it configures and activates itself on start-up, as an unmanaged node would.
    Parameters and the ~/enable service exist in every state; /diagnostics reports the
    lifecycle state in every state.
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(wire.CONTROLLER_NODE, **kwargs)
        ros.declare(self, ControllerNodeConfig)
        ros.declare(self, PolicyConfig, TUNING)
        self.config: ControllerNodeConfig = ros.read(self, ControllerNodeConfig)
        cfg = self.config
        self._model_name = model_source(cfg.model_path)
        self.status_name = wire.status_name(self.get_fully_qualified_name(), wire.CONTROLLER_STATUS)
        self._received = {"samples": 0, "joint_states": 0}
        self._published = {"ticks": 0, "commands": 0, "outputs": 0}
        self._bad_joint_states = 0
        self._operator_enabled = cfg.enabled  # ~/enable: the operator's pause, kept across states
        self._configure_error = ""
        self._endpoints: list[Any] = []  # what configure creates and cleanup destroys
        self.policy: LevelingPolicy | None = None  # exists while active, and only then
        self._joint_pos_m: tuple[float, ...] | None = None
        self._joint_time_s, self._joint_arrived = -math.inf, False
        # One message of each kind serves every publication (a publisher serialises it at
        # once): building a message costs more than the policy's decision at 50 Hz.
        self._target_msg = Float64MultiArray(data=[0.0, 0.0])
        self._output_msg = wire.output_message(np.zeros(len(wire.OUTPUT_LABELS)))
        self._last_decision: Decision | None = None
        self._next_diag_s = -math.inf
        self._diag_pub = self.create_publisher(DiagnosticArray, wire.DIAGNOSTICS, 10)
        self.create_service(SetBool, wire.ENABLE, self._on_enable)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.create_timer(1.0 / cfg.rate_hz, self._tick)
        self._starting = cfg.autostart
        if cfg.autostart:
            if self.trigger_configure() is not TransitionCallbackReturn.SUCCESS:
                raise ModelFileError(self._configure_error or "configure failed")
            if self.trigger_activate() is not TransitionCallbackReturn.SUCCESS:
                raise RuntimeError("activate failed")  # not reached: activate cannot fail
            self._starting = False

    # ------------------------------------------------------------------ lifecycle
    @property
    def lifecycle_state(self) -> str:
        """unconfigured, inactive, active, finalized, or a transition's label."""
        label: str = self._state_machine.current_state[1]
        return label

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            self.config = cfg = ros.read(self, ControllerNodeConfig)
            self._model_name = model_source(cfg.model_path)
            self.model = load_inverse_model(cfg.model_path, cfg.network)
            try:
                check_model_gains(self.model, cfg.max_model_gain_mm_per_deg)
            except ValueError as error:
                raise ModelFileError(f"{self._model_name}: {error}") from error
        except (ModelFileError, TypeError, ValueError) as error:
            self._configure_error = str(error)
            if not self._starting:  # at start-up the error ends the process in one line
                self.get_logger().error(f"configure failed: {error}")
            self._report_now()  # say why at the next tick, not a diagnostics period later
            return TransitionCallbackReturn.FAILURE
        self._configure_error = ""
        self._joint_pos_m, self._joint_time_s, self._joint_arrived = None, -math.inf, False
        self._keepalive = Keepalive(cfg.command_keepalive_s or math.inf)  # 0: never re-send
        self._command_index = cfg.command_index()
        self._cmd_pub = self.create_lifecycle_publisher(
            Float64MultiArray, wire.POSITION_COMMANDS, wire.STREAM_DEPTH
        )
        self._out_pub = self.create_lifecycle_publisher(
            Float64MultiArray, wire.OUTPUT, wire.STREAM_DEPTH
        )
        self._imu = ImuTilt(cfg.imu_mount()) if cfg.input == "imu" else None
        self._angles = (  # the angle input: the inclinometers, or an IMU
            self.create_subscription(Imu, wire.IMU, self._on_imu, qos_profile_sensor_data)
            if self._imu is not None
            else self.create_subscription(
                Vector3Stamped, wire.INCLINATION, self._on_inclination, qos_profile_sensor_data
            )
        )
        joints = self.create_subscription(JointState, wire.JOINT_STATES, self._on_joints, 10)
        self._endpoints = [self._cmd_pub, self._out_pub, self._angles, joints]
        self.get_logger().info(
            f"configured: {cfg.network} from {self._model_name}, {cfg.rate_hz:g} Hz, angles "
            "from "
            + (
                f"the IMU on {self._angles.topic_name} (mount {list(cfg.imu_mount_rpy_deg)} deg)"
                if self._imu is not None
                else self._angles.topic_name
            )
        )
        self._report_now()
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        result = super().on_activate(state)  # the lifecycle publishers
        self.policy = LevelingPolicy(
            self.model,
            self._config(),
            enabled=self._operator_enabled,
            period_s=1.0 / self.config.rate_hz,
        )
        self._last_decision = None
        self.get_logger().info(
            f"activated: step fraction {self.policy.config.step_fraction:g}, "
            + ("enabled" if self._operator_enabled else "disabled until ~/enable")
        )
        return result

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._let_go()
        self.get_logger().info("deactivated: the units stopped where they are, the rig let go")
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._destroy_endpoints()
        self._report_now()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._let_go()
        self._destroy_endpoints()
        return TransitionCallbackReturn.SUCCESS

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.get_logger().error(f"a transition from {state.label} failed: letting go of the rig")
        self._let_go()
        self._destroy_endpoints()
        return TransitionCallbackReturn.SUCCESS  # to unconfigured: configure again to go on

    def _let_go(self) -> None:
        """If active, stop the units where they are, then release the rig (``release``)."""
        if self.policy is not None:
            self.policy.enable(False)
            self._control(self._now_s())  # the stop, and the release after it
        self.policy = None
        self._report_now()

    def _destroy_endpoints(self) -> None:
        for entity in self._endpoints:
            if isinstance(entity, LifecyclePublisher):
                self.destroy_lifecycle_publisher(entity)
            else:
                self.destroy_subscription(entity)
        self._endpoints = []
        self.policy = None

    def destroy_node(self) -> None:
        """Release the rig's command topic (``release``) so a successor may command."""
        if self.policy is not None and self.context.ok():  # active, and the graph is there
            self._release()
        counts = {**self._received, **self._published}
        self.get_logger().info("stopping: " + ", ".join(f"{v} {k}" for k, v in counts.items()))
        super().destroy_node()

    # ------------------------------------------------------------------ parameters
    def _config(self, changes: dict[str, Any] | None = None) -> PolicyConfig:
        return ros.read(self, PolicyConfig, changes)

    def _validate_parameters(self, params: list[Parameter]) -> SetParametersResult:
        changes = {p.name: p.value for p in params}
        try:
            self._config(changes)
            ros.read(self, ControllerNodeConfig, changes)
        except (TypeError, ValueError) as error:
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        self.config = ros.read(self, ControllerNodeConfig)
        if self._endpoints:  # configured: what runs takes the new values at once
            self._keepalive.period_s = self.config.command_keepalive_s or math.inf
            self._command_index = self.config.command_index()
        if self.policy is not None and any(p.name in TUNING for p in params):
            self.policy.reconfigure(self._config())
            self.get_logger().info(f"policy reconfigured: {asdict(self.policy.config)}")

    # ------------------------------------------------------------------ inputs
    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_inclination(self, msg: Vector3Stamped) -> None:
        self._received["samples"] += 1
        if self.policy is not None:  # inactive: received, not used
            self._use_sample((math.degrees(msg.vector.x), math.degrees(msg.vector.y)))

    def _on_imu(self, msg: Imu) -> None:
        self._received["samples"] += 1
        if self.policy is None or self._imu is None:  # inactive: received, not used
            return
        a = msg.linear_acceleration
        theta_deg = self._imu.angles_deg((a.x, a.y, a.z))
        # A non-finite reading goes to the policy as NaN: rejected and counted there.
        self._use_sample((math.nan, math.nan) if theta_deg is None else theta_deg)

    def _use_sample(self, theta_deg: Sequence[float] | np.ndarray) -> None:
        """Give the active policy a sample and decide on it now, not at the next tick."""
        assert self.policy is not None
        now = self._now_s()
        self.policy.add_sample(now, theta_deg)
        self._tick(now)

    def _on_joints(self, msg: JointState) -> None:
        self._received["joint_states"] += 1
        pos = wire.joint_positions(msg.name, msg.position, self.config.joint_names)
        if pos is None:
            self._bad_joint_states += 1  # logged once: a bad stream would flood the log
            self.get_logger().warning(
                f"ignoring joint states without finite {' and '.join(self.config.joint_names)}"
                " positions",
                once=True,
            )
            return
        # Their age is counted from the next tick, which reads the clock anyway (at 100 Hz,
        # a clock reading here was a third of this callback's cost): at most one period late.
        self._joint_pos_m, self._joint_arrived = pos, True

    def _on_enable(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        """The operator's pause inside the active state; remembered in the others."""
        self._operator_enabled = bool(request.data)
        if self.policy is None:
            response.success = False
            response.message = (
                f"{self.lifecycle_state}: not active; levelling will be "
                f"{'enabled' if request.data else 'disabled'} when activated"
            )
        else:
            response.message = self.policy.enable(bool(request.data))
            response.success = True
        self.get_logger().info(f"enable({bool(request.data)}): {response.message}")
        self._tick()  # act (stop the units) and report now, not at the next tick
        return response

    # ------------------------------------------------------------------ control
    def _tick(self, now: float | None = None) -> None:
        """A control step: on the timer, and on every angle sample (``now``: its time)."""
        if now is None:
            now = self._now_s()
        if self._joint_arrived:  # in every state: positions heard while inactive age too
            self._joint_time_s, self._joint_arrived = now, False
        if self.policy is not None:
            self._control(now)
        elif now >= self._next_diag_s:  # not active: the lifecycle state, periodically
            self._next_diag_s = now + self.config.diagnostics_period_s
            self._publish_lifecycle_status()

    def _control(self, now: float) -> None:
        """One control step of the active node: command, output and report."""
        assert self.policy is not None
        fresh = now - self._joint_time_s <= self.config.joint_timeout_s
        decision = self.policy.step(now, self._joint_pos_m if fresh else None)
        self._published["ticks"] += 1
        target_m = self._keepalive.command(now, decision.target_m)
        if target_m is not None:
            self._command_target(target_m)
        if decision.state is State.DISABLED and self._keepalive.release():
            self._release()  # after the stop: the rig is free
        if decision.u_mm is not None and decision.u_interval_mm is not None:
            values_m = wire.output_values_m(decision.u_mm, *decision.u_interval_mm)
            self._output_msg.data = values_m.tolist()  # the labelled layout stays
            self._out_pub.publish(self._output_msg)
            self._published["outputs"] += 1
        previous = self._last_decision
        self._last_decision = decision
        changed = previous is None or previous.state is not decision.state
        if changed:
            self._log_state(decision)
        if changed or now >= self._next_diag_s:
            self._next_diag_s = now + self.config.diagnostics_period_s
            self._publish_diagnostics(decision)

    def _command_target(self, target_m: np.ndarray) -> None:
        """Targets [x, y] in m, sent in the order of ``command_joints``."""
        values = [0.0, 0.0]
        for xy, at in enumerate(self._command_index):
            values[at] = float(target_m[xy])
        self._target_msg.data = values
        self._command(self._target_msg)

    def _release(self) -> None:
        """Let go of the rig, as ``release`` says (the simulated rig frees its command topic
        on an empty command; a ros2_control controller would reject one)."""
        if self.config.release == "empty_command":
            self._command(Float64MultiArray())

    def _command(self, msg: Float64MultiArray) -> None:
        self._cmd_pub.publish(msg)
        self._published["commands"] += 1

    def _log_state(self, decision: Decision) -> None:
        # One call site per severity: rclpy refuses a severity change at one call site.
        log, level = self.get_logger(), _LEVELS[decision.state]
        text = f"{decision.state}: {decision.reason}"
        if level == DiagnosticStatus.ERROR:
            log.error(text)
        elif level == DiagnosticStatus.WARN:
            log.warning(text)
        else:
            log.info(text)

    def _angle_sources(self) -> int:
        """Publishers on the angle input's topic; more than one is reported."""
        sources = self._angles.get_publisher_count()
        if sources > 1:
            self.get_logger().warning(
                f"{sources} publishers on {self._angles.topic_name}: angle samples may not "
                "come from the inclinometer alone",
                throttle_duration_sec=5.0,
            )
        return sources

    def _report_now(self) -> None:
        """Report at the next tick (a lifecycle change), not a period later."""
        self._next_diag_s = -math.inf

    def _publish_lifecycle_status(self) -> None:
        """The report of a node that is not active: its lifecycle state, WARN."""
        label = self.lifecycle_state
        reason = f"configure failed: {self._configure_error}" if self._configure_error else ""
        values = {
            "lifecycle": label,
            "state": "-",
            "reason": reason or f"{label}: not levelling",
            "network": self.config.network,
            "input": self.config.input,
            "model": self._model_name,
            "samples_received": str(self._received["samples"]),
            "joint_states_received": str(self._received["joint_states"]),
        }
        self._send_status(DiagnosticStatus.WARN, f"{label}: not active", values)

    def _publish_diagnostics(self, decision: Decision) -> None:
        level = _LEVELS[decision.state]
        message = f"{decision.state}: {decision.reason}"
        sources = self._angle_sources()
        if (decision.saturated or sources > 1) and level == DiagnosticStatus.OK:
            level = DiagnosticStatus.WARN
        if sources > 1:
            message += f"; {sources} publishers on {self._angles.topic_name}"
        values = {
            "lifecycle": self.lifecycle_state,
            "state": str(decision.state),
            "reason": decision.reason,
            "network": self.config.network,
            "input": f"{self.config.input} on {self._angles.topic_name}",
            "model": self._model_name,
            "theta_filtered_deg": _fmt(decision.theta_filtered_deg),
            "u_mm": _fmt(decision.u_mm),
            "unit_pos_m": _fmt(self._joint_pos_m),
            "last_target_m": _fmt(self._keepalive.last_target_m),
            "samples_received": str(self._received["samples"]),
            "joint_states_received": str(self._received["joint_states"]),
            "rejected_samples": str(self.policy.rejected_samples if self.policy else 0),
            "bad_joint_states": str(self._bad_joint_states),
            "inclination_publishers": str(sources),
        }
        self._send_status(level, message, values)

    def _send_status(self, level: bytes, message: str, values: dict[str, str]) -> None:
        status = DiagnosticStatus(
            level=level,
            name=self.status_name,
            message=message,
            hardware_id=wire.CONTROLLER_NODE,
            values=[KeyValue(key=k, value=v) for k, v in values.items()],
        )
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(msg)


def _fmt(values: Any) -> str:
    if values is None:
        return "-"
    return "[" + ", ".join(f"{float(v):.6g}" for v in values) + "]"


# Started by ``leveling-controller`` (leveling_controller.main): a bad model or parameter is
# one line and exit code 2.
# The events executor: rclpy's wait-set rebuild on every wake-up was most of the node's CPU.
NODE_SPEC = NodeSpec(
    LevelingControllerNode,
    (ModelFileError, TypeError, ValueError, ParameterException),
    events_executor,
)
