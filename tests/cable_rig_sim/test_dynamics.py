"""Dynamics: rest state, mode frequencies, energy, accelerometer effect, payload changes."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from cable_rig_sim.params import diagonals
from cable_rig_sim.physics import CableRig, RigParams
from cable_rig_sim.statics import resolve_cog_offset, solve_statics

G = 9.81


def raw_sensor_deg(rig: CableRig) -> np.ndarray:
    """Ideal inclinometer pair (no filter, no noise): asin(e_k . f / g), [theta_x, theta_y]."""
    e1, e2 = diagonals(rig.params)
    f = rig.specific_force_m_s2
    return np.degrees(np.arcsin([f @ e2 / G, f @ e1 / G]))


def run(rig: CableRig, seconds: float, dt_s: float = 0.005) -> dict[str, np.ndarray]:
    rows: dict[str, list[np.ndarray]] = {"tilt": [], "sensor": [], "u": [], "v": []}
    for _ in range(round(seconds / dt_s)):
        rig.step(dt_s)
        rows["tilt"].append(np.degrees(rig.true_tilt_rad))
        rows["sensor"].append(raw_sensor_deg(rig))
        rows["u"].append(rig.unit_pos_m)
        rows["v"].append(rig.unit_vel_m_s)
    return {k: np.array(v) for k, v in rows.items()}


def test_starts_and_stays_at_rest_in_the_static_equilibrium() -> None:
    p = RigParams(initial_tilt_deg=(5.8, 2.7))
    rig = CableRig(p)
    assert np.degrees(rig.true_tilt_rad) == pytest.approx([5.8, 2.7], abs=1e-6)
    assert raw_sensor_deg(rig) == pytest.approx([5.8, 2.7], abs=1e-6)
    assert np.linalg.norm(rig.specific_force_m_s2) == pytest.approx(G)
    assert np.linalg.norm(rig.orientation_xyzw) == pytest.approx(1.0)
    out = run(rig, 5.0)
    assert np.abs(out["tilt"] - [5.8, 2.7]).max() < 1e-6
    assert rig.angular_velocity_rad_s == pytest.approx(np.zeros(3), abs=1e-12)
    assert rig.time_s == pytest.approx(5.0)


def test_mode_frequencies_match_the_physics_note() -> None:
    f = CableRig(RigParams()).mode_frequencies_hz
    assert f[:2] == pytest.approx([0.29, 0.29], rel=0.15)  # sway of the load about the trolley
    assert f[2:] == pytest.approx([1.8, 1.8], rel=0.15)  # rocking of the payload about the hook


def test_simulated_free_response_shows_both_modes() -> None:
    rig = CableRig(replace(RigParams(), sway_damping_ratio=0.0, rocking_damping_ratio=0.0))
    rig.kick(cog_velocity_m_s=(0.01, 0.0), angular_velocity_rad_s=(0.0, 0.02))
    dt = 0.01
    tilt = run(rig, 40.96, dt)["tilt"][:, 1]
    spectrum = np.abs(np.fft.rfft((tilt - tilt.mean()) * np.hanning(len(tilt))))
    freq = np.fft.rfftfreq(len(tilt), dt)
    low, high = freq < 1.0, freq > 1.0
    assert freq[low][np.argmax(spectrum[low])] == pytest.approx(0.29, rel=0.15)
    assert freq[high][np.argmax(spectrum[high])] == pytest.approx(1.8, rel=0.15)
    assert freq[high][np.argmax(spectrum[high])] == pytest.approx(
        rig.mode_frequencies_hz[2], abs=1.0 / 40.96
    )


def test_no_energy_gain_without_actuation() -> None:
    undamped = CableRig(replace(RigParams(), sway_damping_ratio=0.0, rocking_damping_ratio=0.0))
    damped = CableRig(RigParams())
    for rig in (undamped, damped):
        rig.kick(cog_velocity_m_s=(0.02, -0.01), angular_velocity_rad_s=(0.03, 0.01))
    e0 = undamped.mechanical_energy_j
    energies = []
    for _ in range(3000):
        undamped.step(0.01)
        damped.step(0.01)
        energies.append(damped.mechanical_energy_j)
        assert undamped.mechanical_energy_j == pytest.approx(e0, rel=1e-9)
    assert np.all(np.diff(energies) <= 1e-12 * energies[0])
    assert energies[-1] < 0.5 * energies[0]


def test_energy_only_decays_once_the_units_stop() -> None:
    rig = CableRig(RigParams())
    rig.command([0.03, -0.02])
    run(rig, 3.5)
    assert rig.unit_vel_m_s == pytest.approx([0.0, 0.0], abs=0.0)
    energies = [rig.mechanical_energy_j]
    for _ in range(500):
        rig.step(0.01)
        energies.append(rig.mechanical_energy_j)
    assert energies[0] > 0.0  # the move excited the modes
    assert np.all(np.diff(energies) <= 1e-12 * energies[0])


def test_unit_x_step_gives_the_static_theta_y_change() -> None:
    rig = CableRig(RigParams())
    rig.command([0.02, 0.0])
    out = run(rig, 30.0, 0.01)
    expected = np.degrees(solve_statics(rig.params, np.array([0.02, 0.0])).tilt_rad[0])
    assert expected[1] == pytest.approx(20.0 / 10.3, rel=0.02)
    assert np.degrees(rig.rest_tilt_rad) == pytest.approx(expected, abs=1e-3)
    # Residual sway after 30 s is small and averages out.
    assert out["tilt"][-1000:].mean(axis=0) == pytest.approx(expected, abs=0.01)
    assert np.abs(out["tilt"][:, 0]).max() < 0.01  # unit x hardly touches theta_x


def test_rocking_is_read_larger_than_true_and_sway_hardly_at_all() -> None:
    rig = CableRig(replace(RigParams(), sway_damping_ratio=0.0, rocking_damping_ratio=0.0))
    ratios = []
    for mode in range(4):
        rig.reset()
        shape = 0.01 * rig.model.mode_shapes[:, mode]
        rig.kick(cog_velocity_m_s=shape[:2], angular_velocity_rad_s=shape[2:])
        out = run(rig, 4.0)
        ratios.append(np.abs(out["sensor"]).max() / np.abs(out["tilt"]).max())
    # Sensor 0.2 m above G swinging with the hook: 1 + w^2 (0.2 + |s/r|) / g ~ 4.2.
    assert ratios[2] == pytest.approx(4.2, abs=0.3)
    assert ratios[3] == pytest.approx(4.2, abs=0.3)
    assert max(ratios[:2]) < 0.2  # specific force along the rope in the sway


def test_slider_start_excites_rocking_seen_by_the_sensor() -> None:
    rig = CableRig(RigParams())
    rig.command([0.0, 0.02])
    out = run(rig, 1.5)
    rest_deg = np.degrees(solve_statics(rig.params, out["u"]).tilt_rad[:, 0])
    lag_true = np.abs(out["tilt"][:, 0] - rest_deg).max()
    lag_sensor = np.abs(out["sensor"][:, 0] - rest_deg).max()
    assert lag_true > 0.01  # deg: the body lags and rocks while the slider accelerates
    assert lag_sensor > 2.0 * lag_true


def test_physics_step_is_accurate_against_a_ten_times_smaller_step() -> None:
    traces = []
    for dt in (0.005, 0.0005):
        rig = CableRig(replace(RigParams(initial_tilt_deg=(3.0, -2.0)), physics_dt_s=dt))
        rig.command([0.02, 0.03])
        out = run(rig, 6.0, 0.01)
        traces.append(np.hstack([out["tilt"], out["sensor"]]))
    err = np.abs(traces[0] - traces[1]).max(axis=0)
    # The body is integrated exactly; what remains is the unit's position loop running at
    # the physics step (a slider start shifts by < dt/2), seen by the accelerometer.
    assert err[:2].max() < 5e-3  # deg, true tilt
    assert err[2:].max() < 0.015  # deg, raw accelerometer angle (sensor noise is 0.03)


def test_set_payload_keeps_the_motion_continuous_and_moves_to_the_new_rest() -> None:
    rig = CableRig(RigParams())
    rig.command([0.01, 0.0])
    run(rig, 0.5)
    before = (rig.true_tilt_rad, rig.angular_velocity_rad_s, rig.unit_pos_m)
    rig.set_payload(added_weights=[(10.0, 0.4, 0.0, -0.1)])
    assert rig.true_tilt_rad == pytest.approx(before[0], abs=1e-12)
    assert rig.angular_velocity_rad_s == pytest.approx(before[1], abs=1e-12)
    assert rig.unit_pos_m == pytest.approx(before[2], abs=0.0)
    out = run(rig, 40.0, 0.01)
    expected = solve_statics(rig.params, rig.unit_pos_m, rig.cog_offset_m).tilt_rad[0]
    assert np.degrees(rig.rest_tilt_rad) == pytest.approx(np.degrees(expected), abs=1e-3)
    # 10 kg at +x lowers corners A (on e1) and D (on -e2): theta_y < 0 < theta_x.
    assert np.degrees(expected[1]) < -1.0 < 1.0 < np.degrees(expected[0])
    # The sudden CoG shift starts a slow sway (tau ~ 28 s); over one sway period it averages
    # to the new rest tilt.
    period = round(1.0 / rig.mode_frequencies_hz[0] / 0.01)
    assert out["tilt"][-period:].mean(axis=0) == pytest.approx(np.degrees(expected), abs=0.02)


def test_set_payload_keeps_an_initial_tilt_cog_unless_told_otherwise() -> None:
    rig = CableRig(RigParams(initial_tilt_deg=(2.0, 1.0)))
    cog = rig.cog_offset_m
    rig.set_payload(added_weights=[(5.0, 0.0, 0.3, 0.0)])
    assert rig.cog_offset_m == cog and rig.params.initial_tilt_deg is None
    assert np.degrees(rig.rest_tilt_rad)[0] < 1.5  # 5 kg on the +y side lowers corner B
    rig.set_payload(cog_offset_m=(0.0, 0.0, -0.3))
    assert rig.cog_offset_m == (0.0, 0.0, -0.3)
    with pytest.raises(ValueError, match="payload_mass_kg"):
        rig.set_payload(payload_mass_kg=-1.0)
    rig.set_payload(initial_tilt_deg=(1.0, -1.0))
    assert rig.cog_offset_m == pytest.approx(resolve_cog_offset(rig.params))
    assert np.degrees(rig.rest_tilt_rad) == pytest.approx([1.0, -1.0], abs=1e-3)


def test_reset_returns_to_the_initial_state() -> None:
    rig = CableRig(RigParams(initial_tilt_deg=(1.0, 2.0)))
    start = (rig.true_tilt_rad, rig.specific_force_m_s2)
    rig.command([0.05, 0.05])
    run(rig, 2.0)
    rig.reset()
    assert rig.time_s == 0.0 and rig.unit_pos_m.tolist() == [0.0, 0.0]
    assert rig.target_pos_m.tolist() == [0.0, 0.0]
    assert rig.true_tilt_rad == pytest.approx(start[0], abs=0.0)
    assert rig.specific_force_m_s2 == pytest.approx(start[1], abs=0.0)


def test_seed_reproduces_the_random_gusts() -> None:
    p = replace(RigParams(), wind_force_std_n=5.0)
    a, b, c = CableRig(p, seed=4), CableRig(p, seed=4), CableRig(p, seed=5)
    ta, tb, tc = (run(r, 2.0)["sensor"] for r in (a, b, c))
    assert np.array_equal(ta, tb)
    assert not np.allclose(ta, tc)
    a.reset()
    assert np.array_equal(run(a, 2.0)["sensor"], ta)
