"""Batched inclinometers: rows equal the same sensor alone, per-row streams, and the added
uncertainties: drift (bias random walk) and mounting misalignment."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from angle_sensor_sim.model import (
    Inclinometer,
    InclinometerBatch,
    InclinometerParams,
    SensorErrors,
)
from cable_rig_sim.batch import rotation_matrices
from tests.angle_sensor_sim.test_model import IDEAL, force_for_tilt

G = 9.81
LEVEL = np.array([0.0, 0.0, G])


def test_batched_sensors_equal_the_same_sensors_alone() -> None:
    params = [
        InclinometerParams(),
        InclinometerParams(rate_hz=50.0, dropout_probability=0.2, noise_std_deg=0.1),
        InclinometerParams(bias_deg=(0.3, -0.2), resolution_deg=0.0, lowpass_hz=2.0),
        InclinometerParams(),
    ]
    errors = [SensorErrors()] * 3 + [SensorErrors(0.05, (0.5, -0.3, 2.0))]
    seeds = [3, 4, 5, 6]
    batch = InclinometerBatch(params, seeds, errors)
    alone = [
        Inclinometer(p, seed=s, errors=e) for p, s, e in zip(params, seeds, errors, strict=True)
    ]
    rng = np.random.default_rng(0)
    got = 0
    for k in range(3000):  # over 10 blocks of draws at 50 Hz
        t = k / 100.0
        forces = np.array([force_for_tilt(*rng.uniform(-5, 5, 2)) for _ in params])
        out = batch.update(t, forces)
        for i, sensor in enumerate(alone):
            one = sensor.update(t, forces[i])
            if one is None:
                assert np.all(np.isnan(out[i]))
            else:
                np.testing.assert_allclose(out[i], one, rtol=0, atol=1e-12)
                got += 1
    assert got > 1000
    assert batch.dropouts.tolist() == [s.dropouts for s in alone]


def test_a_rows_noise_depends_only_on_its_own_seed() -> None:
    p = InclinometerParams(noise_std_deg=0.5, resolution_deg=0.0)
    small = InclinometerBatch([p], [9])
    large = InclinometerBatch([InclinometerParams()] * 3 + [p], [1, 2, 3, 9])
    rows_small, rows_large = [], []
    for k in range(2000):
        rows_small.append(small.update(k / 100.0, LEVEL[None])[0])
        rows_large.append(large.update(k / 100.0, np.tile(LEVEL, (4, 1)))[3])
    np.testing.assert_array_equal(np.array(rows_small), np.array(rows_large))


def test_drift_is_a_random_walk_whose_variance_grows_linearly_in_time() -> None:
    sigma = 0.02  # deg/sqrt(s)
    p = replace(IDEAL, rate_hz=10.0)
    n = 600
    sensors = InclinometerBatch([p] * n, list(range(n)), [SensorErrors(sigma)] * n)
    level = np.tile(LEVEL, (n, 1))
    readings = {}
    for k in range(1001):  # 100 s at 10 Hz, level and at rest
        t = k / 10.0
        out = sensors.update(t, level)
        if k in (0, 250, 1000):
            readings[t] = out
    assert np.all(readings[0.0] == 0.0)  # starts without bias
    for t in (25.0, 100.0):
        var = readings[t].var(axis=0)
        # n = 600: the variance estimate has a relative standard error of sqrt(2/n) = 6 %.
        assert var == pytest.approx([sigma**2 * t] * 2, rel=0.25)
    ratio = readings[100.0].var() / readings[25.0].var()
    assert ratio == pytest.approx(4.0, rel=0.3)
    # Off by default: no drift at all.
    plain = InclinometerBatch([IDEAL], [0])
    assert all(np.all(plain.update(k / 10.0, LEVEL[None]) == 0.0) for k in range(0, 100, 5))


def test_a_level_payload_reads_the_mounting_misalignment() -> None:
    mis = (0.6, -0.4, 0.0)  # deg, about body x and y
    sensor = Inclinometer(IDEAL, errors=SensorErrors(misalignment_deg=mis))
    reading = sensor.update(0.0, LEVEL)
    # Independently: the sensor frame is R(mis), so the level table's "up" (0, 0, 1) lies
    # along R^T z in the sensor frame and each axis reads asin(e_k . R^T z).
    rot = rotation_matrices(np.radians([mis[0]]), np.radians([mis[1]]))[0]
    d = math.hypot(0.5, 0.3)
    e1, e2 = np.array([0.5, 0.3, 0.0]) / d, np.array([-0.5, 0.3, 0.0]) / d
    up = rot.T @ np.array([0.0, 0.0, 1.0])
    expected = np.degrees(np.arcsin([up @ e2, up @ e1]))
    assert reading == pytest.approx(expected, abs=1e-12)
    # First order: theta_k = (r x e_k) . z = r_x e_k,y - r_y e_k,x, here about 0.58 deg.
    assert reading[1] == pytest.approx(mis[0] * e1[1] - mis[1] * e1[0], abs=0.01)
    assert abs(reading[1]) > 0.5


def test_a_yaw_misalignment_couples_the_axes_and_leaves_level_at_zero() -> None:
    yaw = SensorErrors(misalignment_deg=(0.0, 0.0, 3.0))
    sensor = Inclinometer(IDEAL, errors=yaw)
    assert sensor.update(0.0, LEVEL) == pytest.approx([0.0, 0.0], abs=1e-12)
    tilted = Inclinometer(IDEAL, errors=yaw)
    reading = tilted.update(0.0, force_for_tilt(0.0, 4.0))
    straight = Inclinometer(IDEAL).update(0.0, force_for_tilt(0.0, 4.0))
    assert straight == pytest.approx([0.0, 4.0], abs=1e-9)
    assert abs(reading[0]) > 0.05  # part of theta_y leaks into theta_x
    with pytest.raises(ValueError, match="misalignment_deg"):
        SensorErrors(misalignment_deg=(0.0, 20.0, 0.0))
    with pytest.raises(ValueError, match="drift_deg_per_sqrt_s"):
        SensorErrors(drift_deg_per_sqrt_s=-1.0)
