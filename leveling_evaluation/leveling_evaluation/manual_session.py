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
import math
import sys
from collections import deque
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from angle_sensor_sim.model import Inclinometer, InclinometerParams
from cable_rig_sim.params import StaticsError, diagonals
from cable_rig_sim.physics import CableRig, RigParams
from cable_rig_sim.statics import solve_statics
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

    def __post_init__(self) -> None:
        if self.adjustments < 1:
            raise ValueError(f"adjustments must be >= 1, got {self.adjustments}")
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

    def residual(gxy: np.ndarray) -> np.ndarray:
        return np.array([_tilt_deg(p, u, (g[0], g[1], -depth_m))[0] for g in gxy]) - tilt_deg

    gx, gy = _newton(residual, start)
    return (float(gx), float(gy), -depth_m)


def level_position_m(
    p: RigParams, cog_m: tuple[float, float, float], start_m: np.ndarray
) -> np.ndarray:
    """Unit positions [u_x, u_y] at which the rest tilt is zero (Newton from ``start_m``)."""
    return _newton(lambda u: _tilt_deg(p, u, cog_m), np.asarray(start_m, float))


# ----------------------------------------------------------------------- the session
class _Session:
    """Rig, sensor and operator in lockstep; publishes through ``emit`` while recording."""

    def __init__(
        self, config: SessionConfig, operator: OperatorParams, seed: int, emit: Emit
    ) -> None:
        rig_seed, sensor_seed, op_seed = (
            int(s.generate_state(1)[0]) for s in np.random.SeedSequence(seed).spawn(3)
        )
        self.config, self.op, self.emit = config, operator, emit
        self.rng = np.random.default_rng(op_seed)
        self.gain_bias = 1.0 + self.rng.normal(0.0, operator.gain_bias_std, 2)
        self.rig = CableRig(RigParams(), seed=rig_seed)
        sensor = InclinometerParams(
            rate_hz=config.inclination_hz, noise_std_deg=config.noise_std_deg
        )
        self.sensor = Inclinometer(sensor, seed=sensor_seed)
        self.recording = True
        self.step_count = 0
        self.js_every = round(1.0 / (config.joint_state_hz * config.dt_s))
        self.true_every = round(1.0 / (config.true_inclination_hz * config.dt_s))
        self.readings: deque[tuple[float, float, float]] = deque(maxlen=400)

    # -- time passing
    @property
    def now(self) -> float:
        """Simulated time in s, on the step grid."""
        return round(self.step_count * self.config.dt_s, 9)

    def advance(self, duration_s: float) -> None:
        for _ in range(max(1, round(duration_s / self.config.dt_s))):
            self._step()

    def _step(self) -> None:
        rig = self.rig
        rig.step(self.config.dt_s)
        self.step_count += 1
        t = self.now  # the step grid (the rig's own clock sums floats and drifts off it)
        reading = self.sensor.update(t, rig.specific_force_m_s2)
        if reading is not None:
            self.readings.append((t, float(reading[0]), float(reading[1])))
        if not self.recording:
            return
        if reading is not None:
            self.emit("inclination", t, tuple(math.radians(v) for v in reading.tolist()))
        if self.step_count % self.js_every == 0:
            self.emit("joint_states", t, (*rig.unit_pos_m.tolist(), *rig.unit_vel_m_s.tolist()))
        if self.step_count % self.true_every == 0:
            self.emit("true_inclination", t, tuple(rig.true_tilt_rad.tolist()))

    def wait_until_stopped(self) -> None:
        """Until both units stand on their targets (the position loop snaps on arrival)."""
        rig = self.rig
        for _ in range(round(60.0 / self.config.dt_s)):
            if not rig.unit_vel_m_s.any() and np.array_equal(rig.unit_pos_m, rig.target_pos_m):
                return
            self._step()

    def wait_steady(self) -> None:
        """Until the readout stays within the operator's spread for a whole window."""
        op, window = self.op, self.op.steady_window_s
        waited = 0.0
        while waited < op.max_steady_wait_s:
            self.advance(0.1)
            waited += 0.1
            if waited < window:
                continue
            recent = np.array([r[1:] for r in self.readings if r[0] > self.now - window])
            if len(recent) and np.ptp(recent, axis=0).max() <= op.steady_spread_deg:
                return

    def read(self) -> np.ndarray:
        """The operator's reading: the mean readout over a short look."""
        t0 = self.now
        self.advance(self._draw(self.op.read_s))
        values = [r[1:] for r in self.readings if r[0] > t0]
        return np.mean(values, axis=0)

    def _draw(self, bounds: tuple[float, float]) -> float:
        return float(self.rng.uniform(*bounds))

    # -- payloads
    def new_payload(self) -> tuple[float, tuple[float, float, float], np.ndarray]:
        """Mass, CoG and true level position of a payload whose rest tilt lies in the box."""
        c, u = self.config, self.rig.unit_pos_m
        limit = self.rig.params.unit_stroke_m - c.stroke_margin_m
        while True:
            tilt = self.rng.uniform(-c.tilt_range_deg, c.tilt_range_deg, 2)
            mass = float(self.rng.uniform(*c.mass_range_kg))
            depth = float(self.rng.uniform(*c.cog_depth_range_m))
            if np.abs(tilt).max() < c.min_tilt_deg:
                continue
            # Cheap screen first (about 13 mm/deg at most), then the exact statics.
            if np.any(np.abs(u - 0.0135 * tilt[::-1]) > limit + 0.01):
                continue
            params = replace(self.rig.params, payload_mass_kg=mass)
            try:
                cog = cog_for_rest_tilt(params, u, tilt, depth)
                level = level_position_m(params, cog, u)
            except StaticsError:  # Newton wandered past the stroke: out of range anyway
                continue
            if np.all(np.abs(level) <= limit):
                return mass, cog, level

    # -- one adjustment
    def adjust(self, index: int) -> Adjustment:
        op, rig = self.op, self.rig
        mass, cog, level_m = self.new_payload()
        tolerance = self._draw(op.tolerance_deg)
        impatient = bool(self.rng.random() < op.impatience)
        self.recording = self.config.record_weight_changes
        rig.set_payload(payload_mass_kg=mass, cog_offset_m=cog)
        rest_start = np.degrees(rig.rest_tilt_rad)
        if impatient:  # hurries the weights on and reads while the payload still swings
            self.advance(self._draw(op.hurried_weight_change_s))
            self.recording = True
            self.advance(0.5)
        else:
            self.advance(self._draw(self.config.weight_change_s))
            self.recording = True
            self.wait_steady()
        t_read = self.now
        reading = first_read = self.read()
        u_start = rig.unit_pos_m
        t_first = t_end = math.nan
        jogs = 0
        while np.abs(reading).max() > tolerance and jogs < op.max_jogs:
            self.advance(self._draw(op.reaction_s))
            # Crossed axes: unit x mends theta_y, unit y mends theta_x; an axis that looks
            # level is left alone.
            gain = op.rule_of_thumb_mm_per_deg * self.gain_bias
            gain = gain * (1.0 + self.rng.normal(0.0, op.jog_error_std, 2))
            crossed = reading[::-1]
            jog_m = np.where(np.abs(crossed) > tolerance, -1e-3 * gain * crossed, 0.0)
            target = rig.command(rig.unit_pos_m + jog_m)
            if jogs == 0:
                t_first = self.now
            self.emit("position_commands", self.now, tuple(target.tolist()))
            jogs += 1
            self.wait_until_stopped()
            t_end = self.now
            self.advance(self._draw(op.pause_s))
            reading = self.read()
        self.advance(op.final_look_s)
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
            u_end_mm=_xy(rig.unit_pos_m * 1e3),
            u_level_change_mm=_xy((level_m - u_start) * 1e3),
            jogs=jogs,
            final_read_deg=_xy(reading),
            final_rest_deg=_xy(np.degrees(rig.rest_tilt_rad)),
            gave_up=bool(np.abs(reading).max() > tolerance),
        )


def _xy(values: np.ndarray) -> tuple[float, float]:
    x, y = values
    return float(x), float(y)


def simulate_session(
    config: SessionConfig, operator: OperatorParams, seed: int, emit: Emit
) -> list[Adjustment]:
    """Run the whole session; every recorded message goes to ``emit``. Deterministic per seed."""
    session = _Session(config, operator, seed, emit)
    session.advance(1.0)  # a moment of the first (centred) payload at rest
    return [session.adjust(i) for i in range(config.adjustments)]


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
        "--record-weight-changes",
        action="store_true",
        help="keep recording while the weights are changed (a larger bag)",
    )
    args = parser.parse_args(argv)
    try:
        config = SessionConfig(
            adjustments=args.adjustments, record_weight_changes=args.record_weight_changes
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
