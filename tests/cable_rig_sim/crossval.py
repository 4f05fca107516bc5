"""Cross-validation of the two engines: the same figures from the native plant and MuJoCo.

`python -m tests.cable_rig_sim.crossval` prints the table of docs/rig.md ("Two engines");
tests/cable_rig_sim/test_engines.py checks the same figures against their bounds.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from angle_sensor_sim.model import Inclinometer, InclinometerParams
from cable_rig_sim.engines import levelling_position_m
from cable_rig_sim.mujoco_rig import MujocoRig
from cable_rig_sim.params import RigParams
from cable_rig_sim.physics import CableRig

Rig = CableRig | MujocoRig
ENGINES: dict[str, Callable[[RigParams], Rig]] = {"native": CableRig, "mujoco": MujocoRig}
MM_PER_DEG = 1000.0 / math.degrees(1.0)
PAPER_START_DEG = (5.8, 2.7)


def gains_mm_per_deg(rig: Rig, h_m: float = 0.005) -> np.ndarray:
    """[[du_x/dtheta_x, du_x/dtheta_y], [du_y/dtheta_x, du_y/dtheta_y]] by central differences."""
    tilt = [
        np.degrees(rig.rest_pose_at(u)[0])
        for u in np.array([[h_m, 0], [-h_m, 0], [0, h_m], [0, -h_m]])
    ]
    dux = (tilt[0] - tilt[1]) / (2 * h_m * 1000)
    duy = (tilt[2] - tilt[3]) / (2 * h_m * 1000)
    return np.linalg.inv(np.column_stack([dux, duy]))


def note_gain_mm_per_deg(p: RigParams) -> float:
    """rig-physics.md: K ~ 17.45 d (sqrt(L0^2 - d^2) + |g_z|) / L0 mm/deg."""
    d, l0 = p.half_diagonal_m, p.leg_rest_length_m
    return MM_PER_DEG * d * (math.sqrt(l0**2 - d**2) + abs(p.cog_offset_m[2])) / l0


def record(rig: Rig, seconds: float, dt_s: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """True tilt and accelerometer angle [theta_x, theta_y] (deg), every dt_s, for seconds."""
    p = rig.params
    ideal = Inclinometer(
        InclinometerParams(
            half_length_m=p.half_length_m, half_width_m=p.half_width_m, gravity_m_s2=p.gravity_m_s2
        )
    )
    true, sensed = [], []
    for _ in range(round(seconds / dt_s)):
        rig.step(dt_s)
        true.append(np.degrees(rig.true_tilt_rad))
        sensed.append(ideal.raw_angles_deg(rig.specific_force_m_s2))
    return np.array(true), np.array(sensed)


def step_response_deg(make: Callable[[RigParams], Rig], move_m: float = 0.02) -> np.ndarray:
    """True tilt (deg) for 20 s after a 20 mm move of unit x from the paper's first start."""
    rig = make(RigParams(initial_tilt_deg=PAPER_START_DEG))
    rig.command([move_m, 0.0])
    return record(rig, 20.0)[0]


def rocking_reading_ratio(make: Callable[[RigParams], Rig]) -> float:
    """How many times the true tilt the (unfiltered) accelerometer angle reads in rocking.

    A rotation-rate kick about world x, then 6 s; the rocking and sway components of both
    signals are fitted as damped sinusoids at the engine's own frequencies (which leaves
    out the legs' and the hook's faster modes) and the rocking amplitudes compared.
    """
    rig = make(RigParams())
    p = rig.params
    rig.kick(angular_velocity_rad_s=(0.02, 0.0))
    true, sensed = record(rig, 6.0, 0.005)
    t = 0.005 * np.arange(1, len(true) + 1)
    basis = [np.ones_like(t)]
    for hz, zeta in ((rig.mode_frequencies_hz[0], p.sway_damping_ratio),
                     (rig.mode_frequencies_hz[2], p.rocking_damping_ratio)):  # fmt: skip
        w = 2 * math.pi * hz
        env = np.exp(-zeta * w * t)
        basis += [env * np.cos(w * t), env * np.sin(w * t)]
    x = np.column_stack(basis)
    amp = []
    for signal in (true[:, 0], sensed[:, 0]):
        coef = np.linalg.lstsq(x, signal, rcond=None)[0]
        amp.append(math.hypot(coef[3], coef[4]))
    return float(amp[1] / amp[0])


def reading_error_m_s2(make: Callable[[RigParams], Rig]) -> np.ndarray:
    """The accelerometer's reading less the specific force of the mount's own motion, on
    the tilt's axes (K, 2), while both units move at full speed from the paper's first
    start, from 0.2 s on (second differences of the drawn mount, the body origin, taken
    into the body frame)."""
    p = RigParams(initial_tilt_deg=PAPER_START_DEG)
    rig = make(p)
    rig.command([0.02, -0.01])  # unit x moves for 2 s, unit y for 1 s
    dt_s = p.physics_dt_s
    mounts, rotations, readings = [], [], []
    for _ in range(150):
        rig.step(dt_s)
        scene = rig.scene()
        mounts.append(scene.origin_m)
        rotations.append(scene.rotation)
        readings.append(rig.specific_force_m_s2)
    x, rot = np.array(mounts), np.array(rotations)
    accel = (x[2:] - 2.0 * x[1:-1] + x[:-2]) / dt_s**2 + [0.0, 0.0, p.gravity_m_s2]
    kinematic = np.einsum("kji,kj->ki", rot[1:-1], accel)
    return (np.array(readings)[1:-1] - kinematic)[20:, :2]


# Far out in the stroke on one unit only: the pairs differ by u_x^2 / (2 L0) = 5 mm, more
# than the legs' stretch under the load (about 1 mm), so a leg goes slack.
SLACK_CASE = RigParams(initial_tilt_deg=(-6.0, 3.0))
SLACK_UNITS_M = np.array([0.10, 0.0])


@dataclass(frozen=True)
class Figures:
    """One engine's figures."""

    gain_by_depth: dict[float, float]  # cog z (m) -> du_x/dtheta_y (mm/deg), 50 kg
    gain_by_mass: dict[float, float]  # mass (kg) -> du_x/dtheta_y, cog z -0.2
    cross_coupling: float  # |du_x/dtheta_x| / du_x/dtheta_y at the defaults
    cog_for_start_m: tuple[float, float]
    levelling_mm: tuple[float, float]
    slack_tilt_deg: tuple[float, float]
    slack_tension_n: tuple[float, float, float, float]
    modes_hz: tuple[float, float, float, float]
    rocking_ratio: float
    reading_error_deg: tuple[float, float]  # mean while the units move, per tilt axis


def figures(engine: str) -> Figures:
    make = ENGINES[engine]
    depth = {
        z: float(gains_mm_per_deg(make(RigParams(cog_offset_m=(0.0, 0.0, -z))))[0, 1])
        for z in (0.1, 0.2, 0.3, 0.5)
    }
    mass = {
        m: float(gains_mm_per_deg(make(RigParams(payload_mass_kg=m)))[0, 1]) for m in (20.0, 200.0)
    }
    k = gains_mm_per_deg(make(RigParams()))
    start = make(RigParams(initial_tilt_deg=PAPER_START_DEG))
    slack = make(SLACK_CASE)
    tilt, tension = slack.rest_pose_at(SLACK_UNITS_M)
    return Figures(
        gain_by_depth=depth,
        gain_by_mass=mass,
        cross_coupling=float(abs(k[0, 0]) / k[0, 1]),
        cog_for_start_m=(start.cog_offset_m[0], start.cog_offset_m[1]),
        levelling_mm=tuple(1000 * levelling_position_m(start)),  # type: ignore[arg-type]
        slack_tilt_deg=tuple(np.degrees(tilt)),  # type: ignore[arg-type]
        slack_tension_n=tuple(tension),  # type: ignore[arg-type]
        modes_hz=tuple(make(RigParams()).mode_frequencies_hz),  # type: ignore[arg-type]
        rocking_ratio=rocking_reading_ratio(make),
        reading_error_deg=tuple(  # type: ignore[arg-type]
            np.degrees(reading_error_m_s2(make).mean(axis=0) / RigParams().gravity_m_s2)
        ),
    )


def _pct(a: float, b: float) -> str:
    return f"{100 * (a - b) / b:+.2f} %"


def table() -> str:
    """The cross-validation table of docs/rig.md, computed now."""
    nat, mj = figures("native"), figures("mujoco")
    rows = [
        "| quantity | native | MuJoCo | MuJoCo vs native | physics note |",
        "|---|---|---|---|---|",
    ]
    for z in nat.gain_by_depth:
        note = note_gain_mm_per_deg(RigParams(cog_offset_m=(0.0, 0.0, -z)))
        a, b = nat.gain_by_depth[z], mj.gain_by_depth[z]
        rows.append(
            f"| K at g_z = -{z} m, 50 kg (mm/deg) | {a:.3f} | {b:.3f} | {_pct(b, a)} | {note:.2f} |"
        )
    for m in nat.gain_by_mass:
        a, b = nat.gain_by_mass[m], mj.gain_by_mass[m]
        rows.append(
            f"| K at {m:g} kg, g_z = -0.2 m (mm/deg) | {a:.3f} | {b:.3f} | {_pct(b, a)} | mass independent |"
        )
    rows.append(
        f"| cross-coupling \\|du_x/dtheta_x\\| / K | {nat.cross_coupling:.1e} | {mj.cross_coupling:.1e} | | ~1 % |"
    )
    rows.append(
        f"| CoG for the start (5.8, 2.7) deg (m) | ({nat.cog_for_start_m[0]:.5f}, {nat.cog_for_start_m[1]:.5f}) | ({mj.cog_for_start_m[0]:.5f}, {mj.cog_for_start_m[1]:.5f}) | | ~(0.033, -0.153) |"
    )
    rows.append(
        f"| levelling position for it (mm) | ({nat.levelling_mm[0]:.3f}, {nat.levelling_mm[1]:.3f}) | ({mj.levelling_mm[0]:.3f}, {mj.levelling_mm[1]:.3f}) | {_pct(mj.levelling_mm[1], nat.levelling_mm[1])} (u_y) | ~(-28, -60) |"
    )
    rows.append(
        f"| slack case: tilt (deg) | ({nat.slack_tilt_deg[0]:.4f}, {nat.slack_tilt_deg[1]:.4f}) | ({mj.slack_tilt_deg[0]:.4f}, {mj.slack_tilt_deg[1]:.4f}) | | |"
    )
    rows.append(
        "| slack case: leg tensions A, B, C, D (N) | "
        + ", ".join(f"{t:.1f}" for t in nat.slack_tension_n)
        + " | "
        + ", ".join(f"{t:.1f}" for t in mj.slack_tension_n)
        + " | | one leg slack |"
    )
    for i, name in enumerate(("sway", "sway", "rocking", "rocking")):
        a, b = nat.modes_hz[i], mj.modes_hz[i]
        rows.append(
            f"| {name} mode (Hz) | {a:.4f} | {b:.4f} | {_pct(b, a)} | {'~0.29' if i < 2 else '~1.8'} |"
        )
    rows.append(
        f"| accelerometer angle / true tilt in rocking | {nat.rocking_ratio:.2f} | {mj.rocking_ratio:.2f} | {_pct(mj.rocking_ratio, nat.rocking_ratio)} | ~3 |"
    )
    rows.append(
        "| accelerometer angle less the mount's motion, units moving (deg) | "
        f"({nat.reading_error_deg[0]:+.4f}, {nat.reading_error_deg[1]:+.4f}) | "
        f"({mj.reading_error_deg[0]:+.4f}, {mj.reading_error_deg[1]:+.4f}) | | 0 |"
    )
    a, b = step_response_deg(CableRig), step_response_deg(MujocoRig)
    rms = float(np.sqrt(np.mean((a - b) ** 2)))
    rows.append(
        f"| 20 mm move of unit x, 20 s: RMS difference of true tilt (deg) | | | {rms:.4f} | change {np.ptp(a[:, 1]):.3f} deg |"
    )
    return "\n".join(rows)


if __name__ == "__main__":
    print(table())
