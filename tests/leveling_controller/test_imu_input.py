"""The tilt from an IMU: the inclinometers' reading of the same specific force, in any mount."""

from __future__ import annotations

import numpy as np
import pytest

from angle_sensor_sim.model import Inclinometer, InclinometerParams, SensorErrors
from leveling_controller.imu_input import ImuMount, ImuTilt, rotation_rpy


def _specific_forces(n: int, rng: np.random.Generator) -> np.ndarray:
    """Specific forces of a table tilted up to 10 deg and accelerating a little (m/s^2)."""
    up = np.column_stack([rng.uniform(-0.17, 0.17, (n, 2)), np.ones(n)])
    up /= np.linalg.norm(up, axis=1, keepdims=True)
    return 9.81 * up + rng.normal(0.0, 0.3, (n, 3))


def test_a_level_imu_reads_zero_and_a_tilt_reads_as_the_inclinometers_read_it() -> None:
    tilt = ImuTilt(ImuMount())
    np.testing.assert_array_equal(tilt.angles_deg([0.0, 0.0, 9.81]), [0.0, 0.0])
    # The sensor simulator's own inclinometer model, an independent implementation.
    inclinometer = Inclinometer(InclinometerParams(), seed=0)
    for f in _specific_forces(200, np.random.default_rng(1)):
        np.testing.assert_allclose(
            tilt.angles_deg(f), inclinometer.raw_angles_deg(f), rtol=0, atol=1e-12
        )


def test_a_rotated_mount_declared_reads_the_table_and_undeclared_reads_the_imu() -> None:
    rpy_deg = (1.5, -2.0, 30.0)
    to_table = rotation_rpy(np.radians(rpy_deg))
    declared, undeclared = ImuTilt(ImuMount(rpy_deg=rpy_deg)), ImuTilt(ImuMount())
    inclinometer = Inclinometer(InclinometerParams(), seed=0)
    # Misalignment as the sensor model states it (a rotation vector of the sensor frame).
    for f_table in _specific_forces(50, np.random.default_rng(2)):
        f_imu = to_table.T @ f_table  # what the rotated IMU measures
        np.testing.assert_allclose(
            declared.angles_deg(f_imu), inclinometer.raw_angles_deg(f_table), atol=1e-12
        )
    level = to_table.T @ np.array([0.0, 0.0, 9.81])
    assert np.max(np.abs(undeclared.angles_deg(level))) > 1.0  # it would "level" the IMU
    assert np.max(np.abs(declared.angles_deg(level))) < 1e-12


def test_rotation_rpy_is_rz_ry_rx() -> None:
    r, p, y = 0.3, -0.2, 1.1

    def axis(k: int, a: float) -> np.ndarray:
        c, s = np.cos(a), np.sin(a)
        i, j = [(1, 2), (2, 0), (0, 1)][k]
        m = np.eye(3)
        m[i, i] = m[j, j] = c
        m[i, j], m[j, i] = -s, s
        return m

    np.testing.assert_allclose(rotation_rpy((r, p, y)), axis(2, y) @ axis(1, p) @ axis(0, r))
    # An IMU mounted rotated but declared level reads what a misaligned inclinometer reads
    # (the sensor model's rotation vector; rpy angles agree with it to first order).
    small = (1e-3, -2e-3, 3e-3)
    errors = SensorErrors(misalignment_deg=tuple(np.degrees(small)))  # type: ignore[arg-type]
    misaligned = Inclinometer(InclinometerParams(), seed=0, errors=errors)
    undeclared = ImuTilt(ImuMount())
    for f in _specific_forces(20, np.random.default_rng(3)):
        np.testing.assert_allclose(
            undeclared.angles_deg(rotation_rpy(small).T @ f),
            misaligned.raw_angles_deg(f),
            atol=1e-3,  # deg: second-order terms (a wrong sense of rotation gives 0.1 deg)
        )


@pytest.mark.parametrize(
    "bad", [[0.0, 0.0, 0.0, 9.81], [np.nan, 0.0, 9.81], [], [0.0, np.inf, 1.0]]
)
def test_anything_but_three_finite_values_is_no_reading(bad: list[float]) -> None:
    assert ImuTilt(ImuMount()).angles_deg(bad) is None


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"rpy_deg": (0.0, 0.0)}, "imu_mount_rpy_deg must be"),
        ({"rpy_deg": (0.0, 200.0, 0.0)}, "imu_mount_rpy_deg must be"),
        ({"table_half_size_m": (0.5, 0.0)}, "table_half_size_m must be"),
        ({"gravity_m_s2": 0.0}, "gravity_m_s2 must be"),
    ],
)
def test_a_bad_mount_is_refused(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        ImuMount(**kwargs)
