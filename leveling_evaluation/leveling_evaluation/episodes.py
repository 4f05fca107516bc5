"""Many closed-loop episodes as one call: the interface between studies and simulators.

An `EpisodeSpec` says everything that makes one episode differ from another (controller,
payload, start, sensor errors, gusts, seed); `simulate` runs a list of them and returns one
`BatchResult` of arrays, episode by episode in the order given. Studies and experiments
build specs and read results. `simulate` steps all episodes of a call at once as arrays
(cable_rig_sim.batch.RigBatch, angle_sensor_sim.model.InclinometerBatch,
leveling_controller.policy.PolicyBatch: the same code the nodes and the lockstep runner run
with N = 1; the classical baseline's rows run baseline.CrossedPI). An episode's numbers
depend only on its own spec and seed: they equal the same episode run alone, exactly for a
batch of the same composition and to rounding (about 1e-13 deg, from the network's matrix
products over the batch) for any other split. On the MuJoCo engine (``engine="mujoco"``)
the rigs are one MjData each (mujoco_rig.MujocoBatch), stepped in turn; the sensors and
policies around them are batched the same way.

    result = simulate([EpisodeSpec("t2fnn", (5.8, 2.7), seed=1)])
    result.settle_s[0], result.true_deg[0]        # s, (K, 2) deg every sample_period_s
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import Field, dataclass, field, replace
from functools import cache
from typing import ClassVar, Protocol, TypeVar, cast

import numpy as np

from angle_sensor_sim.model import InclinometerBatch, InclinometerParams, SensorErrors
from cable_rig_sim.engines import make_batch
from cable_rig_sim.physics import RigParams
from leveling_controller.policy import InverseModel, PolicyBatch, load_inverse_model
from leveling_evaluation.baseline import CrossedPI
from leveling_evaluation.lockstep import EpisodeConfig, run_episode, settling_time_s

__all__ = ["CONTROLLERS", "NETWORKS", "BatchResult", "EpisodeSpec", "simulate"]


class _Dataclass(Protocol):
    __dataclass_fields__: ClassVar[dict[str, Field[object]]]


_Params = TypeVar("_Params", bound=_Dataclass)

NETWORKS = ("t2fnn", "t1fnn")
CONTROLLERS = (*NETWORKS, "pi")  # "pi": the classical baseline (baseline.CrossedPI)
SETTLE_TOL_DEG = 0.2  # the paper's levelling requirement


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode from rest. Angles in deg, lengths in m, forces in N.

    ``rig`` and ``sensor`` name further `RigParams` / `InclinometerParams` fields as
    (name, value) pairs, for uncertainties a study sweeps beyond the common ones below,
    The uncertainties of docs/rig.md that are not parameters of the nodes have fields of
    their own: ``unit_backlash_mm``, ``drift_deg_per_sqrt_s``, ``misalignment_deg``.
    """

    controller: str  # one of CONTROLLERS
    initial_deg: tuple[float, float]
    seed: int = 0
    model_path: str = ""  # "" is the shipped default model
    payload_mass_kg: float = 50.0
    cog_depth_m: float = 0.2
    noise_std_deg: float = 0.03
    bias_deg: tuple[float, float] = (0.0, 0.0)
    wind_force_std_n: float = 0.0
    unit_backlash_mm: float = 0.0  # lead-screw play of the units, off by default
    drift_deg_per_sqrt_s: float = 0.0  # inclinometer bias random walk, off by default
    misalignment_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)  # sensor frame rotation
    duration_s: float = 20.0
    engine: str = "native"  # the rig's engine, "native" or "mujoco" (cable_rig_sim.engines)
    rig: tuple[tuple[str, object], ...] = field(default=())
    sensor: tuple[tuple[str, object], ...] = field(default=())

    def __post_init__(self) -> None:
        if self.controller not in CONTROLLERS:
            raise ValueError(f"controller must be one of {CONTROLLERS}, got {self.controller!r}")

    def episode_config(self) -> EpisodeConfig:
        """The lockstep configuration of this episode."""
        rig = RigParams(
            payload_mass_kg=self.payload_mass_kg,
            cog_offset_m=(0.0, 0.0, -self.cog_depth_m),
            initial_tilt_deg=self.initial_deg,
            wind_force_std_n=self.wind_force_std_n,
        )
        sensor = InclinometerParams(noise_std_deg=self.noise_std_deg, bias_deg=self.bias_deg)
        return EpisodeConfig(
            rig=_with_fields(rig, self.rig),
            sensor=_with_fields(sensor, self.sensor),
            duration_s=self.duration_s,
            seed=self.seed,
            unit_backlash_mm=self.unit_backlash_mm,
            engine=self.engine,
            sensor_errors=SensorErrors(
                self.drift_deg_per_sqrt_s,
                # tuple() takes a list too; the cast states the length, which SensorErrors checks.
                cast("tuple[float, float, float]", tuple(self.misalignment_deg)),
            ),
        )


def _with_fields(params: _Params, changes: tuple[tuple[str, object], ...]) -> _Params:
    """``params`` with the fields named in ``changes`` replaced.

    The names are data (a study's ``rig:``/``sensor:`` factors), so no static type can
    check their values: the dataclass's own validation does, naming the field.
    """
    return replace(params, **dict(changes))


@cache
def network(model_path: str, name: str) -> InverseModel:
    """The inverse model of a spec, loaded once per process."""
    return load_inverse_model(model_path or None, name)


@dataclass(frozen=True)
class BatchResult:
    """Outcomes of N episodes, row i for spec i.

    Attributes:
        t_s: (K,) sample times, every ``sample_period_s`` from the first.
        true_deg: (N, K, 2) true [theta_x, theta_y] at those times.
        unit_pos_m: (N, K, 2) the units' positions [unit_x, unit_y] at those times.
        settle_s: (N,) earliest time from which |true tilt| < 0.2 deg on both axes to the
            end of the episode; inf if never.
        settle_measured_s: (N,) the same from the sensor's samples.
        final_true_deg: (N, 2) true tilt at the end.
        travel_m: (N,) the larger of the two units' travels, from the first step to the end.
    """

    t_s: np.ndarray
    true_deg: np.ndarray
    unit_pos_m: np.ndarray
    settle_s: np.ndarray
    settle_measured_s: np.ndarray
    final_true_deg: np.ndarray
    travel_m: np.ndarray


@dataclass(frozen=True)
class _Trace:
    """Per-step series of N episodes: times (K,); true tilt, measured angles (NaN: no
    sample) in deg and unit positions in m (K, N, 2)."""

    t_s: np.ndarray
    true_deg: np.ndarray
    measured_deg: np.ndarray
    unit_pos_m: np.ndarray


class _Controllers(Protocol):
    """What the loop needs of N controllers: PolicyBatch and baseline.CrossedPI."""

    def add_samples(self, t_s: float, theta_deg: np.ndarray, present: np.ndarray) -> np.ndarray: ...

    def step(
        self, t_s: float, unit_pos_m: np.ndarray, pos_ok: np.ndarray, rows: np.ndarray | None
    ) -> _Targets: ...


class _Targets(Protocol):
    @property
    def target_m(self) -> np.ndarray: ...


def simulate(specs: Sequence[EpisodeSpec], sample_period_s: float = 0.1) -> BatchResult:
    """Run every spec, all at once as arrays; all must share duration_s.

    Episodes whose rigs differ in engine or ``physics_dt_s``, and the baseline's episodes,
    run as separate batches.
    """
    configs = _configs(specs)
    groups: dict[tuple[str, float, bool], list[int]] = {}
    for i, (s, c) in enumerate(zip(specs, configs, strict=True)):
        groups.setdefault((c.engine, c.rig.physics_dt_s, s.controller == "pi"), []).append(i)
    cfg = configs[0]
    every = max(1, round(sample_period_s / cfg.physics_dt_s))
    if len(groups) == 1:  # the study's case: no copy
        return _result(_run_batch(specs, configs), every)
    steps = round(cfg.duration_s / cfg.physics_dt_s)
    shape = (steps, len(specs), 2)
    whole = _Trace(np.empty(steps), np.empty(shape), np.empty(shape), np.empty(shape))
    for key in sorted(groups):
        rows = groups[key]
        part = _run_batch([specs[i] for i in rows], [configs[i] for i in rows])
        for name in ("true_deg", "measured_deg", "unit_pos_m"):
            getattr(whole, name)[:, rows] = getattr(part, name)
        whole.t_s[:] = part.t_s
    return _result(whole, every)


def _configs(specs: Sequence[EpisodeSpec]) -> list[EpisodeConfig]:
    if not specs:
        raise ValueError("simulate needs at least one episode")
    if len({s.duration_s for s in specs}) != 1:
        raise ValueError("all episodes of one call must have the same duration_s")
    return [s.episode_config() for s in specs]


def _controllers(specs: Sequence[EpisodeSpec], configs: Sequence[EpisodeConfig]) -> _Controllers:
    """The baseline's rows (all or none of a batch) or the fuzzy policies."""
    period_s = 1.0 / configs[0].control_rate_hz
    if specs[0].controller == "pi":
        return CrossedPI(len(specs), period_s=period_s)
    keys = sorted({(s.model_path, s.controller) for s in specs})
    models = [network(*k) for k in keys]
    index = [keys.index((s.model_path, s.controller)) for s in specs]
    return PolicyBatch(models, [c.policy for c in configs], index, period_s=period_s)


def _run_batch(specs: Sequence[EpisodeSpec], configs: Sequence[EpisodeConfig]) -> _Trace:
    """The lockstep loop of `lockstep.run_loop`, for N episodes at once."""
    seeds = [c.seed for c in configs]
    rig = make_batch(
        configs[0].engine, [c.rig for c in configs], seeds, [c.unit_backlash_mm for c in configs]
    )
    sensor = InclinometerBatch(
        [c.sensor for c in configs], seeds, [c.sensor_errors for c in configs]
    )
    policy = _controllers(specs, configs)
    cfg = configs[0]
    dt_s, period_s = cfg.physics_dt_s, 1.0 / cfg.control_rate_hz
    steps = round(cfg.duration_s / dt_s)
    shape = (steps, rig.n, 2)
    trace = _Trace(np.empty(steps), np.empty(shape), np.empty(shape), np.empty(shape))
    pos_ok = np.ones(rig.n, dtype=bool)
    next_tick_s = rig.time_s
    for i in range(steps):
        rig.step(dt_s)
        now = rig.time_s
        reading = sensor.update(now, rig.specific_force_m_s2)
        present = ~np.isnan(reading[:, 0])
        sampled = present.any()
        if sampled:
            policy.add_samples(now, reading, present)
        tick = now >= next_tick_s - 1e-9
        if tick:
            next_tick_s += period_s * max(1, math.floor((now - next_tick_s) / period_s) + 1)
        if tick or sampled:  # every row on the timer, a row also on its own samples
            decision = policy.step(now, rig.u, pos_ok, None if tick else present)
            send = np.flatnonzero(~np.isnan(decision.target_m[:, 0]))
            if len(send):
                rig.command(decision.target_m[send], send)
        trace.t_s[i] = now
        trace.true_deg[i] = rig.true_tilt_rad
        trace.measured_deg[i] = reading
        trace.unit_pos_m[i] = rig.u
    np.degrees(trace.true_deg, out=trace.true_deg)
    return trace


def _result(trace: _Trace, every: int) -> BatchResult:
    """BatchResult from the per-step series, kept every ``every`` steps."""
    t_s, true_deg = trace.t_s, trace.true_deg
    outside = np.max(np.abs(true_deg), axis=2) >= SETTLE_TOL_DEG  # (K, N)
    k = len(t_s)
    last = k - 1 - np.argmax(outside[::-1], axis=0)  # last step outside, per episode
    settle = np.where(last == k - 1, math.inf, t_s[np.minimum(last + 1, k - 1)])
    settle = np.where(outside.any(axis=0), settle, 0.0)
    measured = []
    for row in np.swapaxes(trace.measured_deg, 0, 1):  # (K, 2) per episode
        ok = ~np.isnan(row[:, 0])
        measured.append(settling_time_s(t_s[ok], row[ok], SETTLE_TOL_DEG))
    units = trace.unit_pos_m
    kept = slice(every - 1, None, every)
    return BatchResult(
        t_s=t_s[kept].copy(),
        true_deg=np.ascontiguousarray(np.swapaxes(true_deg[kept], 0, 1)),
        unit_pos_m=np.ascontiguousarray(np.swapaxes(units[kept], 0, 1)),
        settle_s=settle.astype(float),
        settle_measured_s=np.array(measured, dtype=float),
        final_true_deg=true_deg[-1].copy(),
        travel_m=np.max(np.abs(units[-1] - units[0]), axis=1),
    )


def _reference_simulate(specs: Sequence[EpisodeSpec], sample_period_s: float = 0.1) -> BatchResult:
    """The per-episode path (one `lockstep.run_episode` each), for the equality test and
    the benchmark baseline only (networks only: the baseline has no per-episode path)."""
    configs = _configs(specs)
    results = [
        run_episode(network(s.model_path, s.controller), c)
        for s, c in zip(specs, configs, strict=True)
    ]
    trace = _Trace(
        results[0].t_s,
        *(
            np.stack([getattr(r, name) for r in results], axis=1)
            for name in ("true_deg", "measured_deg", "unit_pos_m")
        ),
    )
    return _result(trace, max(1, round(sample_period_s / configs[0].physics_dt_s)))
