"""A simulated manual-adjustment session, the way the paper got its 492 experiential pairs.

An operator changes the payload's weights (the payload becomes slantwise), waits until the
angle readout stops swinging, reads it, jogs both linear motion units by a guess from a
rule of thumb, pauses, reads again, and repeats until the payload reads level within a
loose tolerance; then the next weight change. The simulation (``simulate_session``) is pure:
it drives the rig physics and the inclinometer model in lockstep and hands every message
the real rig would publish to a callback. ``record_session`` turns those into a rosbag2-style
MCAP bag, and the CLI ships one::

    python -m leveling_evaluation.manual_session --out bags/manual_session --adjustments 520

The generator's own ground truth (what the operator read, what the rig needed) is returned
and written as ``operator_log.csv`` next to the bag's files; the bag topics never carry it.
"""

from __future__ import annotations

import argparse
import csv
import itertools
import math
import sys
from collections import deque
from collections.abc import Callable, Generator
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from angle_sensor_sim.model import InclinometerBatch, InclinometerParams
from cable_rig_sim.batch import RigBatch
from cable_rig_sim.params import RigParams, StaticsError, diagonals, payload_params
from cable_rig_sim.statics import Bridle, solve_bridle, solve_statics
from leveling_common.interface import (
    INCLINATION,
    JOINT_NAMES,
    JOINT_STATES,
    POSITION_COMMANDS,
    TRUE_INCLINATION,
    resolve,
)

# Bag time zero: 2025-01-01T00:00:00Z. Log times and header stamps are this plus sim time,
# so a replay's /clock (taken from log times) agrees with the stamps.
START_EPOCH_NS = 1_735_689_600 * 1_000_000_000
LOG_NAME = "operator_log.csv"

# emit(kind, t_s, values): kind is one of the keys of TOPICS.
Emit = Callable[[str, float, tuple[float, ...]], None]
TOPICS = {
    "inclination": (resolve(INCLINATION), "geometry_msgs/msg/Vector3Stamped"),
    "joint_states": (resolve(JOINT_STATES), "sensor_msgs/msg/JointState"),
    "true_inclination": (resolve(TRUE_INCLINATION), "geometry_msgs/msg/Vector3Stamped"),
    "position_commands": (resolve(POSITION_COMMANDS), "std_msgs/msg/Float64MultiArray"),
}


@dataclass(frozen=True)
class SessionConfig:
    """The payloads, the recording and the simulation of a session."""

    adjustments: int = 520
    mass_range_kg: tuple[float, float] = (20.0, 80.0)
    cog_depth_range_m: tuple[float, float] = (0.1, 0.5)
    # Rest tilt of each new payload at the units' current positions: uniform in the box,
    # but at least min_tilt_deg on one axis (the weights make the payload visibly slantwise).
    tilt_range_deg: float = 6.0
    min_tilt_deg: float = 1.0
    # The level position must lie this far inside the stroke (room for the operator's misses).
    stroke_margin_m: float = 0.025
    # Time the operator spends changing weights; the recorder is paused meanwhile
    # (rosbag2's pause/resume) unless record_weight_changes.
    weight_change_s: tuple[float, float] = (10.0, 16.0)
    record_weight_changes: bool = False
    inclination_hz: float = 10.0
    joint_state_hz: float = 10.0
    true_inclination_hz: float = 2.0  # ground truth for evaluation only
    noise_std_deg: float = 0.03
    dt_s: float = 0.01
    # Adjustments per stretch, the stretches run side by side (simulate_session); 0: one.
    stretch_adjustments: int = 0

    def __post_init__(self) -> None:
        if self.adjustments < 1:
            raise ValueError(f"adjustments must be >= 1, got {self.adjustments}")
        if self.stretch_adjustments < 0:
            raise ValueError(f"stretch_adjustments must be >= 0, got {self.stretch_adjustments}")
        for name in ("inclination_hz", "joint_state_hz", "true_inclination_hz"):
            steps = 1.0 / (getattr(self, name) * self.dt_s)
            if abs(steps - round(steps)) > 1e-9 or steps < 1:
                raise ValueError(f"{name} must divide 1/dt_s = {1 / self.dt_s:g} Hz")


@dataclass(frozen=True)
class OperatorParams:
    """How the operator reads and jogs. Ranges (lo, hi) are drawn uniformly per use."""

    rule_of_thumb_mm_per_deg: float = 10.5  # "a degree is about a centimetre"
    gain_bias_std: float = 0.08  # this operator's persistent misjudgement, per axis
    jog_error_std: float = 0.10  # relative error of each jog
    tolerance_deg: tuple[float, float] = (0.1, 0.3)  # "looks level", per adjustment
    steady_window_s: float = 2.0  # the readout must stay within steady_spread_deg this long
    steady_spread_deg: float = 0.25
    max_steady_wait_s: float = 40.0
    read_s: tuple[float, float] = (1.0, 1.5)  # eyeballing the readout (its mean)
    reaction_s: tuple[float, float] = (0.3, 0.8)  # from the read to pressing jog
    pause_s: tuple[float, float] = (1.5, 3.0)  # after the units stop, before re-reading
    final_look_s: float = 1.0
    impatience: float = 0.03  # chance of hurrying: reads while the payload still swings
    hurried_weight_change_s: tuple[float, float] = (3.0, 5.0)
    max_jogs: int = 12


@dataclass(frozen=True)
class Adjustment:
    """Ground truth of one adjustment (angles in deg, positions in mm, times in sim s)."""

    index: int
    payload_mass_kg: float
    cog_offset_m: tuple[float, float, float]
    tolerance_deg: float
    impatient: bool
    t_read_start_s: float  # the operator starts the first read
    t_first_motion_s: float  # first jog command
    t_end_s: float  # units at rest after the last jog
    theta_read_deg: tuple[float, float]  # what the operator read before the first jog
    theta_rest_start_deg: tuple[float, float]  # the payload's true rest tilt then
    u_start_mm: tuple[float, float]
    u_end_mm: tuple[float, float]
    u_level_change_mm: tuple[float, float]  # the change that levels it exactly (statics)
    jogs: int
    final_read_deg: tuple[float, float]
    final_rest_deg: tuple[float, float]  # true rest tilt at the final unit positions
    gave_up: bool

    @property
    def u_change_mm(self) -> tuple[float, float]:
        """Unit position change over the adjustment: the pair's u."""
        return (self.u_end_mm[0] - self.u_start_mm[0], self.u_end_mm[1] - self.u_start_mm[1])


# ----------------------------------------------------------------------- statics helpers
def _tilt_deg(
    p: RigParams, unit_pos_m: np.ndarray, cog_m: tuple[float, float, float]
) -> np.ndarray:
    """Rest tilt(s) [theta_x, theta_y] in deg for unit positions (N, 2)."""
    return np.degrees(solve_statics(p, unit_pos_m, cog_m).tilt_rad)


def _newton(residual: Callable[[np.ndarray], np.ndarray], x: np.ndarray) -> np.ndarray:
    """Solve residual(x) = 0 for x (2,); ``residual`` maps probes (3, 2) to residuals (3, 2).

    The probes are x and x plus a 0.1 mm step along each axis (a finite-difference Jacobian).
    """
    probes = np.vstack([np.zeros(2), 1e-4 * np.eye(2)])
    for _ in range(20):
        r = residual(x + probes)
        if np.max(np.abs(r[0])) < 1e-7:
            break
        x = x - np.linalg.solve(((r[1:] - r[0]) / 1e-4).T, r[0])
    return x


def cog_for_rest_tilt(
    p: RigParams, unit_pos_m: np.ndarray, tilt_deg: np.ndarray, depth_m: float
) -> tuple[float, float, float]:
    """CoG offset at ``depth_m`` below the table giving rest tilt ``tilt_deg`` at ``unit_pos_m``.

    Newton on (g_x, g_y), started from the taut-pair relation of rig-physics.md,
    sin(theta_y) = (L0 u_x / d - e1 . G) / |h - G| (and theta_x with e2, u_y).
    """
    e1, e2 = diagonals(p)
    rho = p.apex_height_m + depth_m
    l0_d = p.leg_rest_length_m / p.half_diagonal_m
    sin_t = np.sin(np.radians(tilt_deg))
    rhs = np.array([l0_d * unit_pos_m[1] - rho * sin_t[0], l0_d * unit_pos_m[0] - rho * sin_t[1]])
    start = np.linalg.solve(np.array([e2[:2], e1[:2]]), rhs)
    u = np.atleast_2d(unit_pos_m)

    def residual(gxy: np.ndarray) -> np.ndarray:  # the probes' CoGs as rows of one solve
        bridle = Bridle.of([p] * len(gxy), np.column_stack([gxy, np.full(len(gxy), -depth_m)]))
        tilt_rad = solve_bridle(bridle, np.repeat(u, len(gxy), axis=0)).tilt_rad
        return np.degrees(tilt_rad) - tilt_deg

    gx, gy = _newton(residual, start)
    return (float(gx), float(gy), -depth_m)


def level_position_m(
    p: RigParams, cog_m: tuple[float, float, float], start_m: np.ndarray
) -> np.ndarray:
    """Unit positions [u_x, u_y] at which the rest tilt is zero (Newton from ``start_m``)."""
    return _newton(lambda u: _tilt_deg(p, u, cog_m), np.asarray(start_m, float))


# ----------------------------------------------------------------------- the session
# What an operator's procedure asks of the rig between two of its decisions: a number of
# physics steps, or UNTIL_STOPPED (until both units stand on their targets, at most 60 s).
UNTIL_STOPPED = -1
Wait = Generator[int, None, None]


def _stretch_seeds(seed: int, stretch: int) -> tuple[int, int, int]:
    """(rig, sensor, operator) seeds of a stretch; stretch 0 has the session's own."""
    entropy = seed if stretch == 0 else (seed, stretch)
    rig, sensor, op = (
        int(s.generate_state(1)[0]) for s in np.random.SeedSequence(entropy).spawn(3)
    )
    return rig, sensor, op


class _Stretch:
    """One operator's procedure over consecutive adjustments, as a generator of waits.

    It decides from what a row of the lockstep shows (its readout, its units) and acts on
    that row; the lockstep steps the physics. Messages go to ``messages`` in stretch time.
    """

    def __init__(
        self,
        rows: _Lockstep,
        row: int,
        first: int,
        count: int,
        op_seed: int,
        gain_bias: np.ndarray | None = None,
    ) -> None:
        self.rows, self.row, self.first, self.count = rows, row, first, count
        self.config, self.op = rows.config, rows.op
        self.rng = np.random.default_rng(op_seed)
        # The session's one operator: the first stretch draws its bias, the others share it.
        if gain_bias is None:
            gain_bias = 1.0 + self.rng.normal(0.0, self.op.gain_bias_std, 2)
        self.gain_bias = gain_bias
        # A later stretch's re-centred start falls in a pause of the recorder.
        self.recording = first == 0
        self.end_s = math.nan
        self.readings: deque[tuple[float, float, float]] = deque(maxlen=400)
        self.messages: list[tuple[str, float, tuple[float, ...]]] = []
        self.adjustments: list[Adjustment] = []

    @property
    def now(self) -> float:
        return self.rows.now

    def emit(self, kind: str, t_s: float, values: tuple[float, ...]) -> None:
        if self.recording:
            self.messages.append((kind, t_s, values))

    def _steps(self, duration_s: float) -> int:
        return max(1, round(duration_s / self.config.dt_s))

    def _draw(self, bounds: tuple[float, float]) -> float:
        return float(self.rng.uniform(*bounds))

    @property
    def unit_pos_m(self) -> np.ndarray:
        return self.rows.rig.u[self.row].copy()

    def run(self) -> Wait:
        yield self._steps(1.0)  # a moment of the first (centred) payload at rest
        for i in range(self.first, self.first + self.count):
            self.adjustments.append((yield from self.adjust(i)))

    def wait_steady(self) -> Wait:
        """Until the readout stays within the operator's spread for a whole window."""
        op, window = self.op, self.op.steady_window_s
        waited = 0.0
        while waited < op.max_steady_wait_s:
            yield self._steps(0.1)
            waited += 0.1
            if waited < window:
                continue
            recent = np.array(self._readout_since(self.now - window))
            if len(recent) and np.ptp(recent, axis=0).max() <= op.steady_spread_deg:
                return

    def read(self) -> Generator[int, None, np.ndarray]:
        """The operator's reading: the mean readout over a short look."""
        t0 = self.now
        yield self._steps(self._draw(self.op.read_s))
        mean: np.ndarray = np.mean(self._readout_since(t0), axis=0)
        return mean

    def _readout_since(self, t0_s: float) -> list[tuple[float, float]]:
        """The readout's values after t0_s in time order (found from the newest back)."""
        newest = itertools.takewhile(lambda r: r[0] > t0_s, reversed(self.readings))
        return [r[1:] for r in reversed(list(newest))]

    # -- payloads
    def new_payload(self) -> tuple[float, tuple[float, float, float], np.ndarray]:
        """Mass, CoG and true level position of a payload whose rest tilt lies in the box."""
        c, u, rig_params = self.config, self.unit_pos_m, self.rows.params[self.row]
        limit = rig_params.unit_stroke_m - c.stroke_margin_m
        while True:
            tilt = self.rng.uniform(-c.tilt_range_deg, c.tilt_range_deg, 2)
            mass = float(self.rng.uniform(*c.mass_range_kg))
            depth = float(self.rng.uniform(*c.cog_depth_range_m))
            if np.abs(tilt).max() < c.min_tilt_deg:
                continue
            # Cheap screen first (about 13 mm/deg at most), then the exact statics.
            if np.any(np.abs(u - 0.0135 * tilt[::-1]) > limit + 0.01):
                continue
            params = replace(rig_params, payload_mass_kg=mass)
            try:
                cog = cog_for_rest_tilt(params, u, tilt, depth)
                level = level_position_m(params, cog, u)
            except StaticsError:  # Newton wandered past the stroke: out of range anyway
                continue
            if np.all(np.abs(level) <= limit):
                return mass, cog, level

    # -- one adjustment
    def adjust(self, index: int) -> Generator[int, None, Adjustment]:
        op, rows, row = self.op, self.rows, self.row
        mass, cog, level_m = self.new_payload()
        tolerance = self._draw(op.tolerance_deg)
        impatient = bool(self.rng.random() < op.impatience)
        self.recording = self.config.record_weight_changes
        rows.set_payload(row, mass, cog)
        rest_start = np.degrees(rows.rig.rest_tilt_rad[row])
        if impatient:  # hurries the weights on and reads while the payload still swings
            yield self._steps(self._draw(op.hurried_weight_change_s))
            self.recording = True
            yield self._steps(0.5)
        else:
            yield self._steps(self._draw(self.config.weight_change_s))
            self.recording = True
            yield from self.wait_steady()
        t_read = self.now
        reading = first_read = yield from self.read()
        u_start = self.unit_pos_m
        t_first = t_end = math.nan
        jogs = 0
        while np.abs(reading).max() > tolerance and jogs < op.max_jogs:
            yield self._steps(self._draw(op.reaction_s))
            # Crossed axes: unit x mends theta_y, unit y mends theta_x; an axis that looks
            # level is left alone.
            gain = op.rule_of_thumb_mm_per_deg * self.gain_bias
            gain = gain * (1.0 + self.rng.normal(0.0, op.jog_error_std, 2))
            crossed = reading[::-1]
            jog_m = np.where(np.abs(crossed) > tolerance, -1e-3 * gain * crossed, 0.0)
            target = rows.rig.command((self.unit_pos_m + jog_m)[None], np.array([row]))[0]
            if jogs == 0:
                t_first = self.now
            self.emit("position_commands", self.now, tuple(target.tolist()))
            jogs += 1
            yield UNTIL_STOPPED
            t_end = self.now
            yield self._steps(self._draw(op.pause_s))
            reading = yield from self.read()
        yield self._steps(op.final_look_s)
        return Adjustment(
            index=index,
            payload_mass_kg=mass,
            cog_offset_m=cog,
            tolerance_deg=tolerance,
            impatient=impatient,
            t_read_start_s=t_read,
            t_first_motion_s=t_first,
            t_end_s=t_end,
            theta_read_deg=_xy(first_read),
            theta_rest_start_deg=_xy(rest_start),
            u_start_mm=_xy(u_start * 1e3),
            u_end_mm=_xy(self.unit_pos_m * 1e3),
            u_level_change_mm=_xy((level_m - u_start) * 1e3),
            jogs=jogs,
            final_read_deg=_xy(reading),
            final_rest_deg=_xy(np.degrees(rows.rig.rest_tilt_rad[row])),
            gave_up=bool(np.abs(reading).max() > tolerance),
        )


class _Lockstep:
    """Rigs and sensors of many stretches in lockstep, a batch row each (RigBatch and
    InclinometerBatch): a row's numbers are what the same stretch gives alone."""

    def __init__(self, config: SessionConfig, operator: OperatorParams, seeds: list[int]) -> None:
        self.config, self.op = config, operator
        self.params = [RigParams() for _ in seeds]  # each row's, as its payload changes
        self.rig = RigBatch(self.params, seeds)
        self.step_count = 0
        self.js_every = round(1.0 / (config.joint_state_hz * config.dt_s))
        self.true_every = round(1.0 / (config.true_inclination_hz * config.dt_s))

    @property
    def now(self) -> float:
        """Simulated time in s, on the step grid (the rig's own clock sums floats)."""
        return round(self.step_count * self.config.dt_s, 9)

    def set_payload(self, row: int, mass_kg: float, cog_m: tuple[float, float, float]) -> None:
        """Row ``row`` takes a new payload and swings from where it is (CableRig.set_payload);
        the other rows carry on exactly."""
        old = self.rig
        self.params[row] = payload_params(
            self.params[row], old.cog_offsets_m[row], payload_mass_kg=mass_kg, cog_offset_m=cog_m
        )
        cogs = old.cog_offsets_m.copy()
        cogs[row] = cog_m
        self.rig = RigBatch(self.params, old.seeds, cog_offsets_m=cogs)
        self.rig.adopt(old, [row])

    def run(self, stretches: list[_Stretch], sensor_seeds: list[int]) -> None:
        """Step every row until every stretch has finished its adjustments."""
        c = self.config
        sensor = InclinometerBatch(
            [InclinometerParams(rate_hz=c.inclination_hz, noise_std_deg=c.noise_std_deg)]
            * len(stretches),
            sensor_seeds,
        )
        waits = [s.run() for s in stretches]
        wake = np.zeros(len(stretches), dtype=np.int64)  # step at which a row decides next
        until_stopped = np.zeros(len(stretches), dtype=bool)
        done = np.zeros(len(stretches), dtype=bool)

        def resume(i: int) -> None:
            while True:
                try:
                    wait = next(waits[i])
                except StopIteration:
                    done[i], wake[i], until_stopped[i] = True, -1, False
                    stretches[i].recording, stretches[i].end_s = False, self.now
                    return
                if wait != UNTIL_STOPPED:
                    wake[i], until_stopped[i] = self.step_count + wait, False
                    return
                rig = self.rig  # a new batch after a payload change
                if rig.v[i].any() or not np.array_equal(rig.u[i], rig.target[i]):
                    wake[i], until_stopped[i] = self.step_count + round(60.0 / c.dt_s), True
                    return

        for i in range(len(stretches)):
            resume(i)
        while not done.all():
            self.rig.step(c.dt_s)
            self.step_count += 1
            self._record(stretches, sensor.update(self.now, self.rig.specific_force_m_s2))
            due = wake == self.step_count
            if until_stopped.any():
                rig = self.rig
                stopped = ~rig.v.any(axis=1) & (rig.u == rig.target).all(axis=1)
                due |= until_stopped & stopped
            for i in np.flatnonzero(due).tolist():
                resume(i)

    def _record(self, stretches: list[_Stretch], readings_deg: np.ndarray) -> None:
        t, n = self.now, self.step_count
        rig = self.rig
        sampled = np.flatnonzero(~np.isnan(readings_deg[:, 0]))
        for i in sampled.tolist():
            x, y = readings_deg[i].tolist()
            stretches[i].readings.append((t, x, y))
            stretches[i].emit("inclination", t, (math.radians(x), math.radians(y)))
        if n % self.js_every == 0:
            for i, s in enumerate(stretches):
                s.emit("joint_states", t, (*rig.u[i].tolist(), *rig.v[i].tolist()))
        if n % self.true_every == 0:
            tilt = rig.true_tilt_rad
            for i, s in enumerate(stretches):
                s.emit("true_inclination", t, tuple(tilt[i].tolist()))


def _xy(values: np.ndarray) -> tuple[float, float]:
    x, y = values
    return float(x), float(y)


def simulate_session(
    config: SessionConfig, operator: OperatorParams, seed: int, emit: Emit
) -> list[Adjustment]:
    """Run the whole session; every recorded message goes to ``emit``. Deterministic per seed.

    A session of more than ``config.stretch_adjustments`` adjustments runs as stretches of
    that many, side by side as batch rows, and is recorded one stretch after the other: each
    stretch starts with the units centred, as if the operator had re-centred them during a
    weight change, with its own random streams. ``stretch_adjustments = 0`` runs the whole
    session as one stretch.
    """
    size = config.stretch_adjustments or config.adjustments
    counts = [min(size, config.adjustments - first) for first in range(0, config.adjustments, size)]
    seeds = [_stretch_seeds(seed, k) for k in range(len(counts))]
    rows = _Lockstep(config, operator, [rig for rig, _, _ in seeds])
    stretches: list[_Stretch] = []
    for k, count in enumerate(counts):
        bias = stretches[0].gain_bias if stretches else None
        stretches.append(_Stretch(rows, k, k * size, count, seeds[k][2], bias))
    rows.run(stretches, [sensor for _, sensor, _ in seeds])
    return _concatenate(stretches, emit)


def _concatenate(stretches: list[_Stretch], emit: Emit) -> list[Adjustment]:
    """The stretches one after the other in time: messages to ``emit``, the adjustments."""
    adjustments: list[Adjustment] = []
    offset_s = 0.0
    for s in stretches:
        for kind, t_s, values in s.messages:
            emit(kind, round(offset_s + t_s, 9), values)
        adjustments += [
            replace(
                a,
                t_read_start_s=round(offset_s + a.t_read_start_s, 9),
                t_first_motion_s=round(offset_s + a.t_first_motion_s, 9),
                t_end_s=round(offset_s + a.t_end_s, 9),
            )
            for a in s.adjustments
        ]
        offset_s = round(offset_s + s.end_s, 9)
    return adjustments


# ----------------------------------------------------------------------- recording
def _encoders() -> dict[str, Callable[[object], bytes]]:
    """Exact CDR encoders per kind (mcap_ros2's serializer: no rclpy padding trap)."""
    from mcap_ros2._dynamic import serialize_dynamic

    from leveling_bag import schema

    return {
        kind: serialize_dynamic(type_name, schema.message_definition(type_name))[type_name]
        for kind, (_, type_name) in TOPICS.items()
    }


def message_dict(kind: str, stamp_ns: int, values: tuple[float, ...]) -> dict:
    """The message of ``kind`` as the serializer takes it (SI units, REP-103)."""
    header = {"stamp": {"sec": stamp_ns // 10**9, "nanosec": stamp_ns % 10**9}}
    if kind in ("inclination", "true_inclination"):
        vector = {"x": values[0], "y": values[1], "z": 0.0}
        return {"header": {**header, "frame_id": "payload"}, "vector": vector}
    if kind == "joint_states":
        return {
            "header": {**header, "frame_id": ""},
            "name": list(JOINT_NAMES),
            "position": list(values[:2]),
            "velocity": list(values[2:]),
            "effort": [],  # the units report no force
        }
    return {"layout": {"dim": [], "data_offset": 0}, "data": list(values)}


def _topics() -> list:
    from rclpy.qos import QoSProfile, qos_profile_sensor_data

    from leveling_bag import schema
    from leveling_bag.topic import Topic

    reliable = schema.qos_dict(QoSProfile(depth=10))
    sensor = schema.qos_dict(qos_profile_sensor_data)
    return [
        Topic(name, type_name, (sensor if kind == "inclination" else reliable,),
              schema.type_hash(type_name))
        for kind, (name, type_name) in TOPICS.items()
    ]  # fmt: skip


def record_session(
    out: Path,
    config: SessionConfig,
    operator: OperatorParams,
    seed: int,
    tap: Emit | None = None,
) -> list[Adjustment]:
    """Simulate a session and record it as a zstd-compressed bag directory ``out``.

    ``tap`` sees every message recorded (tests compare the bag against it).

    Raises:
        BagError: ``out`` exists and is not empty, or cannot be created.
    """
    from leveling_bag.writer import BagWriter

    encoders = _encoders()
    # Long chunks: compression works on many messages, and there is no recorder to kill.
    with BagWriter(out, compression="zstd", chunk_interval_s=120.0) as writer:
        for topic in _topics():
            writer.add_topic(topic)
        names = {kind: name for kind, (name, _) in TOPICS.items()}

        def emit(kind: str, t_s: float, values: tuple[float, ...]) -> None:
            ns = START_EPOCH_NS + round(t_s * 1e9)
            writer.write(names[kind], encoders[kind](message_dict(kind, ns, values)), ns, ns)
            if tap is not None:
                tap(kind, t_s, values)

        adjustments = simulate_session(config, operator, seed, emit)
    write_log(out / LOG_NAME, adjustments)
    return adjustments


def write_log(path: Path, adjustments: list[Adjustment]) -> None:
    """The ground truth as CSV, one row per adjustment; tuples spread over _x/_y columns."""
    rows = []
    for a in adjustments:
        row: dict[str, object] = {}
        for key, value in asdict(a).items():
            if isinstance(value, tuple):
                suffixes = ("x", "y", "z")[: len(value)]
                row.update({f"{key}_{s}": repr(v) for s, v in zip(suffixes, value, strict=True)})
            else:
                row[key] = repr(value) if isinstance(value, float) else value
        rows.append(row)
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)


def main(argv: list[str] | None = None) -> int:
    """CLI: simulate a session and write its bag; errors are one line, exit code 1."""
    from leveling_bag.errors import BagError

    parser = argparse.ArgumentParser(
        prog="python -m leveling_evaluation.manual_session",
        description=__doc__.split("\n")[0],
    )
    parser.add_argument("--out", type=Path, required=True, help="bag directory to create")
    parser.add_argument("--adjustments", type=int, default=SessionConfig.adjustments)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--stretch-adjustments",
        type=int,
        default=0,
        help="run the session as stretches of this many adjustments side by side, each "
        "starting with the units centred (faster; other draws); 0: one stretch (the shipped "
        "bag)",
    )
    parser.add_argument(
        "--record-weight-changes",
        action="store_true",
        help="keep recording while the weights are changed (a larger bag)",
    )
    args = parser.parse_args(argv)
    try:
        config = SessionConfig(
            adjustments=args.adjustments,
            record_weight_changes=args.record_weight_changes,
            stretch_adjustments=args.stretch_adjustments,
        )
        adjustments = record_session(args.out, config, OperatorParams(), args.seed)
    except (BagError, ValueError) as exc:
        print(f"manual_session: error: {exc}", file=sys.stderr)
        return 1
    size = sum(f.stat().st_size for f in args.out.iterdir())
    jogs = sum(a.jogs for a in adjustments)
    print(
        f"{args.out}: {len(adjustments)} adjustments, {jogs} jogs, "
        f"{adjustments[-1].t_end_s:.0f} s simulated, {size / 1e6:.2f} MB"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
