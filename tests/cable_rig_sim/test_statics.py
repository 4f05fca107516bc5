"""Statics: the crossed gain, its dependence on mass and CoG depth, initial tilt, slack legs."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from cable_rig_sim.params import RigParams
from cable_rig_sim.statics import (
    StaticsTable,
    corners_m,
    resolve_cog_offset,
    rotation_vector_from_up,
    solve_statics,
    total_mass_kg,
)

MM_PER_DEG = 1000.0 / math.degrees(1.0)


def gains_mm_per_deg(p: RigParams) -> np.ndarray:
    """[[du_x/dtheta_x, du_x/dtheta_y], [du_y/dtheta_x, du_y/dtheta_y]] by central differences."""
    h = 0.005
    u = np.array([[h, 0.0], [-h, 0.0], [0.0, h], [0.0, -h]])
    tilt = np.degrees(solve_statics(p, u).tilt_rad)
    dtheta_dux = (tilt[0] - tilt[1]) / (2 * h * 1000)  # deg/mm, [d theta_x, d theta_y]
    dtheta_duy = (tilt[2] - tilt[3]) / (2 * h * 1000)
    return np.linalg.inv(np.column_stack([dtheta_dux, dtheta_duy]))


def note_gain(p: RigParams) -> float:
    """rig-physics.md: K ~ 17.45 * d * (sqrt(L0^2 - d^2) + |g_z|) / L0 mm/deg."""
    d, l0 = p.half_diagonal_m, p.leg_rest_length_m
    return MM_PER_DEG * d * (math.sqrt(l0**2 - d**2) + abs(p.cog_offset_m[2])) / l0


def test_crossed_gain_sign_and_size_at_default_cog() -> None:
    k = gains_mm_per_deg(RigParams())
    # Unit x acts on theta_y, unit y on theta_x, positive slope, about 10 mm/deg.
    assert k[0, 1] == pytest.approx(10.3, abs=0.3)
    assert k[1, 0] == pytest.approx(10.3, abs=0.3)
    assert abs(k[0, 0]) < 0.01 * k[0, 1] and abs(k[1, 1]) < 0.01 * k[1, 0]
    assert k[0, 1] == pytest.approx(note_gain(RigParams()), rel=0.01)


@pytest.mark.parametrize("mass_kg", [20.0, 200.0])
def test_gain_nearly_independent_of_mass(mass_kg: float) -> None:
    base = gains_mm_per_deg(RigParams())[0, 1]
    other = gains_mm_per_deg(RigParams(payload_mass_kg=mass_kg))[0, 1]
    assert other == pytest.approx(base, rel=0.02)
    assert other != base  # the legs do stretch more under a heavier load


@pytest.mark.parametrize(("cog_z_m", "expected"), [(-0.1, 9.3), (-0.3, 11.2), (-0.5, 13.2)])
def test_gain_grows_with_cog_depth(cog_z_m: float, expected: float) -> None:
    p = RigParams(cog_offset_m=(0.0, 0.0, cog_z_m))
    k = gains_mm_per_deg(p)
    assert k[0, 1] == pytest.approx(expected, rel=0.03)
    assert k[0, 1] == pytest.approx(note_gain(p), rel=0.01)


def test_inverse_map_close_to_linear_over_six_degrees() -> None:
    grid = np.linspace(-0.062, 0.062, 13)
    ux, uy = np.meshgrid(grid, grid, indexing="ij")
    u_mm = 1000 * np.column_stack([ux.ravel(), uy.ravel()])
    theta_deg = np.degrees(solve_statics(RigParams(), u_mm / 1000).tilt_rad)
    assert np.abs(theta_deg).max() == pytest.approx(6.0, abs=0.2)
    x = np.column_stack([theta_deg, np.ones(len(theta_deg))])
    coef, *_ = np.linalg.lstsq(x, u_mm, rcond=None)
    assert np.abs(u_mm - x @ coef).max() < 1.0
    assert coef[1, 0] == pytest.approx(10.3, abs=0.3)
    assert abs(coef[0, 0]) < 0.02 * coef[1, 0]


def test_initial_tilt_gives_the_documented_cog_and_levelling_position() -> None:
    p = RigParams(initial_tilt_deg=(5.8, 2.7))
    cog = resolve_cog_offset(p)
    assert cog[2] == -0.2
    # rig-physics.md: about (0.033, -0.153) m. First order: sin(theta) = -e . G / |h - G|.
    assert cog[0] == pytest.approx(0.033, abs=0.003)
    assert cog[1] == pytest.approx(-0.153, abs=0.008)
    assert np.degrees(solve_statics(p, np.zeros(2), cog).tilt_rad[0]) == pytest.approx(
        [5.8, 2.7], abs=1e-8
    )
    u = np.zeros(2)  # Newton on the statics for the levelling position
    for _ in range(8):
        tilt = solve_statics(p, u, cog).tilt_rad[0]
        jac = np.column_stack(
            [(solve_statics(p, u + du, cog).tilt_rad[0] - tilt) / 1e-5 for du in np.eye(2) * 1e-5]
        )
        u = u - np.linalg.solve(jac, tilt)
    assert 1000 * u == pytest.approx([-28.0, -60.0], abs=2.0)


def test_equilibrium_balances_forces_and_leaves_a_leg_slack() -> None:
    p = RigParams(cog_offset_m=(0.02, -0.03, -0.2))
    pose = solve_statics(p, np.array([[0.0, 0.0], [0.10, 0.0], [-0.02, 0.12]]))
    corners = corners_m(p)
    weight = total_mass_kg(p) * p.gravity_m_s2
    for h, t, up in zip(pose.hook_m, pose.leg_tension_n, pose.up, strict=True):
        legs = (h - corners) / np.linalg.norm(h - corners, axis=1)[:, None]
        # The legs hold the hook against the rope's pull W along "up".
        assert t @ legs == pytest.approx(weight * up, abs=1e-6 * weight)
    assert np.all(pose.leg_tension_n[0] > 0.0)  # units at 0: four legs of equal length
    assert np.sum(pose.leg_tension_n[1:] == 0.0, axis=1).tolist() == [1, 1]


def test_table_interpolation_matches_the_direct_solve() -> None:
    p = RigParams(initial_tilt_deg=(5.8, 2.7))
    cog = resolve_cog_offset(p)
    table = StaticsTable(p, cog)
    u = np.random.default_rng(3).uniform(-0.15, 0.15, (400, 2))
    pose = solve_statics(p, u, cog)
    # Operating range: rest tilt within +-10 deg (the controller works within +-6 deg).
    near = np.all(np.abs(np.degrees(pose.tilt_rad)) < 10.0, axis=1)
    assert near.sum() > 100
    exact = rotation_vector_from_up(pose.up[near])
    looked_up = np.array([table.rotation(*row) for row in u[near]])
    err_deg = np.degrees(np.abs(exact - looked_up).max(axis=1))
    # Largest near the lines where a leg goes slack (kinks); the 5 mm grid keeps it at
    # sensor resolution there and far below it elsewhere.
    assert err_deg.max() < 0.02
    assert np.median(err_deg) < 0.001


def test_table_endpoints_are_the_grid() -> None:
    p = replace(RigParams(), statics_grid_step_m=0.01)
    table = StaticsTable(p, resolve_cog_offset(p))
    assert table.grid_m[0] == -0.15 and table.grid_m[-1] == 0.15 and len(table.grid_m) == 31
