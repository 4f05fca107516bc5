"""Benchmark of the lockstep rig: real-time factor and accuracy of the physics step.

Run: ``.venv/bin/python -m tests.benchmarks.bench_rig``. Prints one figure a line.

Episode: the experiment runner's loop, 20 s simulated at a 100 Hz control/IMU rate,
``rig.command``, ``rig.step(0.01)``, ``sensor.update(rig.time_s, rig.specific_force_m_s2)``
every step, starting from a (5.8, 2.7) deg tilt and commanding the levelling position.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from angle_sensor_sim.model import Inclinometer, InclinometerParams
from cable_rig_sim.engines import make_rig
from cable_rig_sim.physics import CableRig, RigParams

EPISODE_S = 20.0
STEP_S = 0.01
LEVEL_M = (-0.0282, -0.0612)


def episode(params: RigParams, engine: str = "native") -> float:
    """Wall time of one lockstep episode as the runner does it (after construction)."""
    rig = make_rig(engine, params, seed=1)
    sensor = Inclinometer(InclinometerParams(), seed=1)
    start = time.perf_counter()
    for k in range(round(EPISODE_S / STEP_S)):
        if k == 100:
            rig.command(LEVEL_M)
        rig.step(STEP_S)
        sensor.update(rig.time_s, rig.specific_force_m_s2)
    return time.perf_counter() - start


def trace(params: RigParams) -> np.ndarray:
    """[true theta_x, theta_y, accelerometer theta_x, theta_y] in deg at every step."""
    rig = CableRig(params, seed=1)
    ideal = Inclinometer(InclinometerParams())
    rows = []
    for k in range(round(EPISODE_S / STEP_S)):
        if k == 100:
            rig.command(LEVEL_M)
        rig.step(STEP_S)
        rows.append(
            [*np.degrees(rig.true_tilt_rad), *ideal.raw_angles_deg(rig.specific_force_m_s2)]
        )
    return np.array(rows)


def main() -> None:
    base = RigParams(initial_tilt_deg=(5.8, 2.7))
    start = time.perf_counter()
    CableRig(base)
    print(
        f"rig construction (CoG solve, rest pose, body model): {time.perf_counter() - start:.3f} s"
    )
    print(f"episode: {EPISODE_S:g} s simulated, step({STEP_S}) + sensor.update per step, one core")
    reference = trace(replace(base, physics_dt_s=0.0005))
    for dt in (0.0005, 0.001, 0.0025, 0.005, 0.01):
        p = replace(base, physics_dt_s=dt)
        wall = min(episode(p) for _ in range(3))
        err = np.abs(trace(p) - reference).max(axis=0)
        default = "  <- default" if dt == RigParams().physics_dt_s else ""
        print(
            f"physics_dt_s={dt:<7g} real-time factor {EPISODE_S / wall:5.0f}x  "
            f"max |error| vs 0.5 ms: true tilt {err[:2].max():.4f} deg, "
            f"accelerometer angle {err[2:].max():.4f} deg{default}"
        )
    # The same episode on both engines, same run (issue: MuJoCo at least 50x real time).
    walls = {e: min(episode(base, e) for _ in range(3)) for e in ("native", "mujoco")}
    start = time.perf_counter()
    make_rig("mujoco", base)
    print(
        f"MuJoCo rig construction (CoG for the tilt, statics, modes): {time.perf_counter() - start:.3f} s"
    )
    for e, wall in walls.items():
        print(
            f"engine {e:<6} episode real-time factor {EPISODE_S / wall:5.0f}x "
            f"({wall / walls['native']:.2f}x the native engine's wall time)"
        )


if __name__ == "__main__":
    main()
