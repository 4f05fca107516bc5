"""Closed-loop episodes without ROS: rig, inclinometer and controller in lockstep.

The same pure pieces the nodes wrap, at their rates on one simulated clock: the rig is
stepped by ``physics_dt_s`` (the rig node's step), the inclinometer sees every step's
specific force (the /rig/imu stream) and emits at its own rate, the controller steps on
every sample as it arrives (deciding on it at once, one per control period on average) and
on its timer at ``control_rate_hz``, as the node does. A command acts from the next
physics step on, as a message would. The objects are the N = 1 rows of the batched classes
(`episodes.simulate` runs many episodes through the batched ones with this same loop), so
both paths give the same numbers.

    result = run_episode(paper_model(), EpisodeConfig(rig=RigParams(initial_tilt_deg=(5.8, 2.7))))
    result.settling_time_s()
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol

import numpy as np

from angle_sensor_sim.model import Inclinometer, InclinometerParams, SensorErrors
from cable_rig_sim.engines import ENGINES, make_rig, unknown_engine
from cable_rig_sim.params import RigParams
from leveling_common.validation import positive_finite
from leveling_controller.policy import Decision, InverseModel, LevelingPolicy, PolicyConfig

if TYPE_CHECKING:
    from cable_rig_sim.engines import Rig

__all__ = [
    "Controller",
    "EpisodeConfig",
    "EpisodeResult",
    "SampleHook",
    "run_episode",
    "run_loop",
    "settling_time_s",
]

# Maps (t_s, reading_deg or None) to what the controller receives: dropouts, NaN, spikes.
SampleHook = Callable[[float, np.ndarray | None], np.ndarray | None]


class Controller(Protocol):
    """What the loop drives: LevelingPolicy, or e.g. a data-collection policy."""

    def add_sample(self, t_s: float, theta_deg: object) -> bool: ...

    def step(self, t_s: float, unit_pos_m: object) -> Decision: ...


@dataclass(frozen=True)
class EpisodeConfig:
    """One closed-loop run: plant, sensor, controller tuning, timing."""

    rig: RigParams = field(default_factory=RigParams)
    sensor: InclinometerParams = field(default_factory=InclinometerParams)
    policy: PolicyConfig = field(default_factory=PolicyConfig)
    duration_s: float = 30.0
    physics_dt_s: float = 0.01
    control_rate_hz: float = 50.0
    seed: int = 0
    unit_backlash_mm: float = 0.0  # lead-screw play of the units (docs/rig.md), off
    sensor_errors: SensorErrors = field(default_factory=SensorErrors)  # drift, misalignment
    engine: str = "native"  # the rig's engine (cable_rig_sim.engines)

    def __post_init__(self) -> None:
        positive_finite(self, "duration_s", "physics_dt_s", "control_rate_hz")
        if self.engine not in ENGINES:
            raise unknown_engine(self.engine)


@dataclass(frozen=True)
class EpisodeResult:
    """Time series of one episode, one row per physics step (after the step).

    Attributes:
        t_s: (N,) simulated time.
        true_deg: (N, 2) true [theta_x, theta_y].
        measured_deg: (N, 2) the sample the controller received at this step, NaN if none.
        unit_pos_m: (N, 2) unit positions [unit_x, unit_y].
        command_m: (N, 2) the accepted target in force (0 before the first command).
        state: (N,) controller state after the latest control step (str).
        output_mm: (N, 2) the network's change [u_x, u_y] at the latest evaluation, NaN
            before the first.
        start_pos_m: (2,) unit positions at the start.
        speed_limit_mps: the units' speed limit.
    """

    t_s: np.ndarray
    true_deg: np.ndarray
    measured_deg: np.ndarray
    unit_pos_m: np.ndarray
    command_m: np.ndarray
    state: np.ndarray
    output_mm: np.ndarray
    start_pos_m: np.ndarray
    speed_limit_mps: float

    def settling_time_s(self, tol_deg: float = 0.2, measured: bool = False) -> float:
        """See :func:`settling_time_s`; ``measured`` uses the sensor's samples."""
        if measured:
            ok = ~np.isnan(self.measured_deg[:, 0])
            return settling_time_s(self.t_s[ok], self.measured_deg[ok], tol_deg)
        return settling_time_s(self.t_s, self.true_deg, tol_deg)

    @property
    def final_true_deg(self) -> np.ndarray:
        return self.true_deg[-1].copy()

    @property
    def travel_floor_s(self) -> float:
        """Physical floor: the largest unit travel to the final position at the speed limit."""
        travel_m = np.max(np.abs(self.unit_pos_m[-1] - self.start_pos_m))
        return float(travel_m / self.speed_limit_mps)


def settling_time_s(t_s: np.ndarray, theta_deg: np.ndarray, tol_deg: float = 0.2) -> float:
    """Earliest time from which |theta| < tol_deg on both axes to the end (inf: never).

    Returns 0.0 when the series is inside the band throughout.
    """
    outside = np.flatnonzero(np.max(np.abs(theta_deg), axis=1) >= tol_deg)
    if outside.size == 0:
        return 0.0
    last = int(outside[-1])
    return math.inf if last == len(t_s) - 1 else float(t_s[last + 1])


def run_loop(
    rig: Rig,
    sensor: Inclinometer,
    controller: Controller,
    duration_s: float,
    physics_dt_s: float = 0.01,
    control_rate_hz: float = 50.0,
    sample_hook: SampleHook | None = None,
) -> EpisodeResult:
    """Run prepared objects in lockstep for duration_s from the rig's current time."""
    n = round(duration_s / physics_dt_s)
    period_s = 1.0 / control_rate_hz
    t = np.empty(n)
    true_deg, measured, pos, cmd, out = (np.full((n, 2), math.nan) for _ in range(5))
    states = np.empty(n, dtype=object)
    start_pos_m = rig.unit_pos_m
    command = rig.target_pos_m
    output = np.full(2, math.nan)
    state = ""
    next_tick_s = rig.time_s
    for i in range(n):
        rig.step(physics_dt_s)
        now = rig.time_s
        reading = sensor.update(now, rig.specific_force_m_s2)
        if sample_hook is not None:
            reading = sample_hook(now, reading)
        if reading is not None:
            controller.add_sample(now, reading)
            measured[i] = reading
        tick = now >= next_tick_s - 1e-9
        if tick:
            next_tick_s += period_s * max(1, math.floor((now - next_tick_s) / period_s) + 1)
        if tick or reading is not None:  # the node steps on its timer and on every sample
            decision = controller.step(now, rig.unit_pos_m)
            state = str(decision.state)
            if decision.target_m is not None:
                command = rig.command(decision.target_m)
            if decision.u_mm is not None:
                output = decision.u_mm
        t[i] = now
        true_deg[i] = np.degrees(rig.true_tilt_rad)
        pos[i] = rig.unit_pos_m
        cmd[i] = command
        out[i] = output
        states[i] = state
    return EpisodeResult(
        t,
        true_deg,
        measured,
        pos,
        cmd,
        states.astype(str),
        out,
        start_pos_m,
        rig.params.unit_speed_limit_mps,
    )


def run_episode(
    model: InverseModel,
    config: EpisodeConfig | None = None,
    sample_hook: SampleHook | None = None,
) -> EpisodeResult:
    """One episode from rest: a fresh rig, sensor and LevelingPolicy running ``model``."""
    cfg = config or EpisodeConfig()
    rig = make_rig(cfg.engine, cfg.rig, cfg.seed, cfg.unit_backlash_mm)
    sensor = Inclinometer(cfg.sensor, seed=cfg.seed, errors=cfg.sensor_errors)
    policy = LevelingPolicy(model, cfg.policy, period_s=1.0 / cfg.control_rate_hz)
    return run_loop(
        rig, sensor, policy, cfg.duration_s, cfg.physics_dt_s, cfg.control_rate_hz, sample_hook
    )
