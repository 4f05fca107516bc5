"""Inclinometer model: geometry, rate, low-pass, noise, quantisation, bias, range, dropouts."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from angle_sensor_sim.model import Inclinometer, InclinometerParams
from cable_rig_sim.physics import CableRig, RigParams

G = 9.81
IDEAL = InclinometerParams(noise_std_deg=0.0, resolution_deg=0.0)


def force_for_tilt(theta_x_deg: float, theta_y_deg: float) -> np.ndarray:
    """Specific force at rest for a body whose diagonals rise by the given angles."""
    d = math.hypot(0.5, 0.3)
    e1, e2 = np.array([0.5, 0.3]) / d, np.array([-0.5, 0.3]) / d
    rhs = G * np.sin(np.radians([theta_y_deg, theta_x_deg]))
    fxy = np.linalg.solve(np.array([e1, e2]), rhs)
    return np.array([fxy[0], fxy[1], math.sqrt(G**2 - fxy @ fxy)])


def feed(sensor: Inclinometer, force: np.ndarray, seconds: float, rate_hz: float = 100.0):
    out = []
    for k in range(round(seconds * rate_hz)):
        r = sensor.update(k / rate_hz, force)
        if r is not None:
            out.append(r)
    return np.array(out)


def test_reads_each_diagonal_and_agrees_with_the_rig_at_rest() -> None:
    reading = Inclinometer(IDEAL).update(0.0, force_for_tilt(4.0, -1.5))
    assert reading == pytest.approx([4.0, -1.5], abs=1e-9)
    rig = CableRig(RigParams(initial_tilt_deg=(5.8, 2.7)))
    reading = Inclinometer(IDEAL).update(rig.time_s, rig.specific_force_m_s2)
    assert reading == pytest.approx(np.degrees(rig.true_tilt_rad), abs=1e-9)


def test_output_rate_follows_rate_hz_on_a_fixed_grid() -> None:
    sensor = Inclinometer(InclinometerParams(rate_hz=20.0))
    times = [
        k / 100 for k in range(1000) if sensor.update(k / 100, force_for_tilt(0, 0)) is not None
    ]
    assert len(times) == 200
    assert np.diff(times) == pytest.approx(np.full(199, 0.05), abs=1e-9)
    slow = Inclinometer(InclinometerParams(rate_hz=20.0))  # input slower than the output
    n = sum(slow.update(k / 8, force_for_tilt(0, 0)) is not None for k in range(80))
    assert n == 80


def test_noise_and_quantisation_statistics() -> None:
    p = InclinometerParams(noise_std_deg=0.03, resolution_deg=0.01, bias_deg=(0.1, -0.05))
    out = feed(Inclinometer(p, seed=1), force_for_tilt(1.234, -2.345), 300.0)
    assert len(out) == 6000
    steps = out / 0.01
    assert np.abs(steps - np.round(steps)).max() < 1e-6  # on the resolution grid
    # Noise plus uniform quantisation error: sqrt(0.03^2 + 0.01^2 / 12).
    assert out.std(axis=0) == pytest.approx([0.0301, 0.0301], rel=0.05)
    sem = 0.0301 / math.sqrt(len(out))
    assert out.mean(axis=0) == pytest.approx([1.334, -2.395], abs=4 * sem + 1e-4)
    corr = np.corrcoef(out[:-1, 0], out[1:, 0])[0, 1]
    assert abs(corr) < 0.05  # white from sample to sample


def test_quantisation_alone_errs_by_at_most_half_a_step() -> None:
    p = InclinometerParams(noise_std_deg=0.0, resolution_deg=0.05)
    for theta in np.linspace(-3.0, 3.0, 37):
        r = Inclinometer(p).update(0.0, force_for_tilt(theta, -theta))
        assert np.abs(r - [theta, -theta]).max() <= 0.025 + 1e-9


def test_lowpass_is_first_order_at_lowpass_hz() -> None:
    sensor = Inclinometer(replace(IDEAL, rate_hz=1000.0, lowpass_hz=5.0))
    sensor.update(0.0, force_for_tilt(0.0, 0.0))
    tau = 1.0 / (2 * math.pi * 5.0)
    dt = 1e-3
    out = [sensor.update(k * dt, force_for_tilt(0.0, 1.0)) for k in range(1, 200)]
    t = np.arange(1, 200) * dt
    assert np.array(out)[:, 1] == pytest.approx(1.0 - np.exp(-t / tau), abs=1e-6)


def test_saturates_at_range_and_drops_out_reproducibly() -> None:
    r = Inclinometer(replace(IDEAL, range_deg=10.0)).update(0.0, force_for_tilt(15.0, -12.0))
    assert r.tolist() == [10.0, -10.0]
    p = InclinometerParams(dropout_probability=0.2)
    a, b, c = Inclinometer(p, seed=7), Inclinometer(p, seed=7), Inclinometer(p, seed=8)
    force = force_for_tilt(1.0, 1.0)
    stream = [[s.update(k / 100, force) for k in range(4000)] for s in (a, b, c)]
    drops = [sum(r is None for r in s[::5]) for s in stream]
    assert drops[0] == a.dropouts and drops[0] / 800 == pytest.approx(0.2, abs=0.05)
    same = all(
        (x is None and y is None) or (x is not None and y is not None and np.array_equal(x, y))
        for x, y in zip(stream[0], stream[1], strict=True)
    )
    assert same
    assert [x is None for x in stream[0]] != [x is None for x in stream[2]]


def test_non_finite_input_is_rejected_without_poisoning_the_filter() -> None:
    sensor = Inclinometer(IDEAL)
    assert sensor.update(0.0, force_for_tilt(1.0, 2.0)) is not None
    assert sensor.update(0.05, np.array([np.nan, 0.0, G])) is None
    assert sensor.update(0.05, np.array([0.0, G])) is None
    assert sensor.rejected_inputs == 2
    assert sensor.update(0.05, force_for_tilt(1.0, 2.0)) == pytest.approx([1.0, 2.0])


def test_time_going_backwards_restarts_the_model() -> None:
    sensor = Inclinometer(IDEAL)
    feed(sensor, force_for_tilt(3.0, 0.0), 1.0)
    assert sensor.update(0.0, force_for_tilt(-1.0, 0.0)) == pytest.approx([-1.0, 0.0])


def test_rocking_reads_larger_than_true_through_the_whole_chain() -> None:
    rig = CableRig(replace(RigParams(), rocking_damping_ratio=0.0))
    shape = 0.01 * rig.model.mode_shapes[:, 2]
    rig.kick(cog_velocity_m_s=shape[:2], angular_velocity_rad_s=shape[2:])
    sensor = Inclinometer(replace(IDEAL, rate_hz=100.0))
    meas, true = [], []
    for _ in range(400):
        rig.step(0.01)
        meas.append(sensor.update(rig.time_s, rig.specific_force_m_s2))
        true.append(np.degrees(rig.true_tilt_rad))
    meas_amp = np.abs(np.array(meas[100:])).max()
    true_amp = np.abs(np.array(true[100:])).max()
    # 4.2 from the accelerometer effect, times |H(1.8 Hz)| = 0.94 of the 5 Hz low-pass.
    assert meas_amp / true_amp == pytest.approx(4.2 * 0.94, rel=0.1)


def test_params_validate_with_the_field_name() -> None:
    for field, value in [
        ("rate_hz", 0.0),
        ("noise_std_deg", -0.1),
        ("dropout_probability", 1.0),
        ("bias_deg", (0.1,)),
        ("lowpass_hz", float("nan")),
    ]:
        with pytest.raises(ValueError, match=field):
            InclinometerParams(**{field: value})


def test_bias_and_resolution_are_bounded_so_quantisation_cannot_overflow() -> None:
    for field, value in [
        ("resolution_deg", 1e-310),  # v / resolution overflowed round() to infinity
        ("resolution_deg", 1e-7),
        ("bias_deg", (1e307, 0.0)),
        ("bias_deg", (0.0, -90.5)),
    ]:
        with pytest.raises(ValueError, match=field):
            InclinometerParams(**{field: value})
    InclinometerParams(resolution_deg=0.0, bias_deg=(90.0, -90.0))  # the limits are allowed
    # The largest bias and the finest step: saturated before quantising, on the range.
    p = InclinometerParams(noise_std_deg=0.0, resolution_deg=1e-6, bias_deg=(90.0, -90.0))
    assert feed(Inclinometer(p), force_for_tilt(0.0, 0.0), 0.2)[-1].tolist() == [30.0, -30.0]
    # A step that does not divide the range: the saturated reading stays within it.
    p = replace(p, resolution_deg=0.7)
    assert np.abs(feed(Inclinometer(p), force_for_tilt(0.0, 0.0), 0.2)).max() <= 30.0
