"""Linear motion units: stroke, speed and acceleration limits, braking in time, commands."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from cable_rig_sim.actuators import unit_step
from cable_rig_sim.physics import CableRig, RigParams

V, A = 0.01, 0.1


def profile(start: float, target: float, dt: float, steps: int, vel: float = 0.0) -> np.ndarray:
    rows = [(start, vel)]
    for _ in range(steps):
        rows.append(unit_step(*rows[-1], target, dt, V, A))
    return np.array(rows)


@pytest.mark.parametrize("dt", [0.005, 0.001, 0.0173])
@pytest.mark.parametrize("distance", [0.02, -0.06, 0.0004, 3e-7])
def test_fixed_target_is_reached_within_limits_without_overshoot(
    dt: float, distance: float
) -> None:
    out = profile(0.0, distance, dt, round(10.0 / dt))
    pos, vel = out[:, 0], out[:, 1]
    assert np.all(np.abs(vel) <= V * (1 + 1e-12))
    assert np.all(np.abs(np.diff(vel)) <= A * dt * (1 + 1e-9))
    assert np.all(np.sign(distance) * np.diff(pos) >= 0.0)  # monotone approach
    assert np.all(np.abs(pos) <= abs(distance) * (1 + 1e-12))  # never past the target
    assert pos[-1] == pytest.approx(distance, abs=1e-12) and vel[-1] == 0.0
    # Time-optimal within a step or two: |d|/v + v/a for a long move.
    if abs(distance) > V**2 / A:
        t_done = dt * np.argmax(np.isclose(pos, distance, rtol=0, atol=1e-12))
        assert t_done == pytest.approx(abs(distance) / V + V / A, abs=3 * dt)


def test_random_command_sequences_respect_all_limits() -> None:
    rng = np.random.default_rng(0)
    p = RigParams()
    rig = CableRig(p)
    pos, vel = [rig.unit_pos_m], [rig.unit_vel_m_s]
    for _ in range(60):
        rig.command(rng.uniform(-0.2, 0.2, 2))  # some beyond the stroke: clamped
        for _ in range(rng.integers(1, 40)):
            rig.step(p.physics_dt_s)
            pos.append(rig.unit_pos_m)
            vel.append(rig.unit_vel_m_s)
    pos, vel = np.array(pos), np.array(vel)
    assert np.abs(pos).max() <= p.unit_stroke_m
    assert np.abs(vel).max() <= p.unit_speed_limit_mps * (1 + 1e-12)
    accel = np.abs(np.diff(vel, axis=0)) / p.physics_dt_s
    assert accel.max() <= p.unit_accel_limit_mps2 * (1 + 1e-9)
    assert np.abs(vel).max() > 0.99 * p.unit_speed_limit_mps  # the sequence did exercise it


def test_reversal_overshoots_at_most_the_braking_distance() -> None:
    out = profile(0.0, 0.05, 0.005, 400)  # cruising at full speed after 2 s
    assert out[-1, 1] == pytest.approx(V)
    back = profile(out[-1, 0], out[-1, 0], 0.005, 100, vel=out[-1, 1])
    assert back[:, 0].max() - out[-1, 0] <= V**2 / (2 * A) + V * 0.005
    assert back[-1, 0] == pytest.approx(out[-1, 0], abs=1e-12)


def test_command_clamps_to_the_stroke_and_rejects_bad_input() -> None:
    rig = CableRig(replace(RigParams(), unit_stroke_m=0.1))
    assert rig.command([0.3, -0.05]).tolist() == [0.1, -0.05]
    assert rig.target_pos_m.tolist() == [0.1, -0.05]
    for bad in ([0.1], [0.1, 0.2, 0.3], [[0.1, 0.2]], [np.nan, 0.0], [0.0, np.inf]):
        with pytest.raises(ValueError, match="targets"):
            rig.command(bad)
    assert rig.target_pos_m.tolist() == [0.1, -0.05]  # a rejected command changes nothing
    for _ in range(2000):
        rig.step(0.01)
    assert rig.unit_pos_m.tolist() == pytest.approx([0.1, -0.05], abs=1e-12)


def test_step_rejects_bad_dt() -> None:
    rig = CableRig(RigParams())
    for bad in (0.0, -0.01, float("nan")):
        with pytest.raises(ValueError, match="dt_s"):
            rig.step(bad)
