"""Two single-axis accelerometer inclinometers on the payload's diagonals (no ROS).

Each sensor reads asin(e_k . f / g) of the specific force f at its mount, so any
acceleration of the mount shows up as tilt. The sensor along diagonal D1 (C->A) reads
theta_y, the one along D2 (D->B) reads theta_x. Signal chain per axis: internal
first-order low-pass (run at the input rate), sampling at ``rate_hz``, bias, white noise,
saturation, quantisation (kept within the range), optional dropout. Optional mounting
misalignment (a fixed rotation of the sensor frame on the body) and drift (a random walk of
the bias). `InclinometerBatch` runs N sensor pairs as arrays; `Inclinometer`, which the ROS
node and the lockstep runner use, is its N = 1 row.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from angle_sensor_sim import kernels
from leveling_common.validation import all_finite, non_negative_finite, positive_finite

# Smallest quantisation step (0 turns quantisation off) and largest bias, deg.
MIN_RESOLUTION_DEG = 1e-6
MAX_BIAS_DEG = 90.0


@dataclass(frozen=True)
class InclinometerParams:
    """Inclinometer model; angles in degrees as on an inclinometer's datasheet."""

    rate_hz: float = 20.0
    noise_std_deg: float = 0.03
    resolution_deg: float = 0.01
    bias_deg: tuple[float, float] = (0.0, 0.0)  # [theta_x, theta_y]
    lowpass_hz: float = 5.0
    range_deg: float = 30.0
    dropout_probability: float = 0.0
    gravity_m_s2: float = 9.81
    # Mount geometry: the two diagonals of the worktable (same defaults as the rig).
    half_length_m: float = 0.5
    half_width_m: float = 0.3

    def __post_init__(self) -> None:
        all_finite(self)
        positive_finite(self, "rate_hz", "lowpass_hz", "range_deg", "gravity_m_s2")
        positive_finite(self, "half_length_m", "half_width_m")
        non_negative_finite(self, "noise_std_deg", "resolution_deg")
        if not 0.0 <= self.dropout_probability < 1.0:
            raise ValueError(
                f"dropout_probability must be in [0, 1), got {self.dropout_probability}"
            )
        if 0.0 < self.resolution_deg < MIN_RESOLUTION_DEG:
            raise ValueError(
                f"resolution_deg must be 0 (off) or at least {MIN_RESOLUTION_DEG}, "
                f"got {self.resolution_deg}"
            )
        if len(self.bias_deg) != 2 or max(abs(b) for b in self.bias_deg) > MAX_BIAS_DEG:
            raise ValueError(
                f"bias_deg must be [theta_x, theta_y] within +-{MAX_BIAS_DEG} deg, "
                f"got {self.bias_deg}"
            )
        if self.range_deg > 90.0:
            raise ValueError(f"range_deg must be at most 90, got {self.range_deg}")


@dataclass(frozen=True)
class SensorErrors:
    """Errors of a real installation beyond the datasheet's white noise and fixed bias.

    Both are off by default; the node declares them as parameters of their own, and the
    batched studies set them per episode.
    """

    # Bias instability as a random walk: the bias of each axis drifts by
    # drift_deg_per_sqrt_s * sqrt(t) (one sigma) from 0 at the first sample.
    drift_deg_per_sqrt_s: float = 0.0
    # Mounting misalignment: rotation vector [about x, y, z] of the sensor frame on the
    # body, deg. A level table reads asin(z . R e_k) on each axis.
    misalignment_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        non_negative_finite(self, "drift_deg_per_sqrt_s")
        mis = self.misalignment_deg
        if (
            len(mis) != 3
            or not all(isinstance(m, int | float) and math.isfinite(m) for m in mis)
            or max(abs(m) for m in mis) > 10.0
        ):
            raise ValueError(f"misalignment_deg must be [about x, y, z] within +-10 deg, got {mis}")


def sensor_axes(p: InclinometerParams, errors: SensorErrors) -> tuple[np.ndarray, np.ndarray]:
    """Sensitive axes in the body frame of the sensors reading theta_x and theta_y.

    Nominally the diagonals e2 = (-a, b)/d and e1 = (a, b)/d; a misalignment rotates both
    by the rotation vector ``misalignment_deg`` (Rodrigues' formula).
    """
    d = math.hypot(p.half_length_m, p.half_width_m)
    a, b = p.half_length_m / d, p.half_width_m / d
    e1, e2 = np.array([a, b, 0.0]), np.array([-a, b, 0.0])
    r = np.radians(np.asarray(errors.misalignment_deg, float))
    angle = float(np.linalg.norm(r))
    if angle == 0.0:
        return e2, e1
    k = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]]) / angle
    rot = np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)
    return rot @ e2, rot @ e1


class InclinometerBatch:
    """N sensor pairs, each with its own parameters and random streams, stepped as arrays.

    Row i's noise, dropouts and drift depend only on seeds[i]: noise and dropout are drawn
    every sample (so the stream does not depend on dropouts), in blocks per row. The signal
    chain runs in compiled row loops (`kernels`), the same code at any N.
    """

    _BLOCK = 256  # random draws are made in blocks, consumed one sample at a time

    def __init__(
        self,
        params: Sequence[InclinometerParams],
        seeds: Sequence[int],
        errors: Sequence[SensorErrors] | None = None,
    ) -> None:
        if len(params) != len(seeds) or not params:
            raise ValueError(f"need one seed per sensor, got {len(params)} and {len(seeds)}")
        self.params = list(params)
        self.seeds = [int(s) for s in seeds]
        self.errors = [SensorErrors()] * len(params) if errors is None else list(errors)
        if len(self.errors) != len(params):
            raise ValueError(f"need one SensorErrors per sensor, got {len(self.errors)}")
        axes = [sensor_axes(p, e) for p, e in zip(params, self.errors, strict=True)]
        self._axes = np.array(axes)  # (N, 2, 3): rows read theta_x, theta_y
        col = np.array
        self._inv_g = 1.0 / col([p.gravity_m_s2 for p in params])
        self._tau_s = col([1.0 / (2.0 * math.pi * p.lowpass_hz) for p in params])
        self._period_s = col([1.0 / p.rate_hz for p in params])
        self._noise_std = col([p.noise_std_deg for p in params])
        self._bias = col([p.bias_deg for p in params], dtype=float)
        self._range = col([p.range_deg for p in params])
        self._resolution = col([p.resolution_deg for p in params])
        self._dropout = col([p.dropout_probability for p in params])
        self._drift = col([e.drift_deg_per_sqrt_s for e in self.errors])
        self._ok = np.zeros(len(params), dtype=bool)
        self._due = np.zeros(len(params), dtype=bool)
        self._none = np.full((len(params), 2), math.nan)
        self._none.flags.writeable = False  # returned between samples: nobody may fill it
        self.reset()

    @property
    def n(self) -> int:
        return len(self.params)

    def reset(self, rows: np.ndarray | None = None) -> None:
        """Forget filter states and sample clocks, re-seed the streams (all or some rows)."""
        n = self.n
        if rows is None:
            self._rng = [np.random.default_rng(s) for s in self.seeds]
            self._drift_rng = [np.random.default_rng([s, 1]) for s in self.seeds]
            self._noise = np.zeros((n, self._BLOCK, 2))
            self._uniform = np.zeros((n, self._BLOCK))
            self._walk = np.zeros((n, self._BLOCK, 2))
            self._draw = np.full(n, self._BLOCK)
            self.filtered_deg = np.zeros((n, 2))
            self._started = np.zeros(n, dtype=bool)
            self._last_t_s = np.full(n, -math.inf)
            self._t0_s = np.zeros(n)
            self._next_index = np.zeros(n, dtype=np.int64)
            self.drift_deg = np.zeros((n, 2))
            self._last_sample_s = np.zeros(n)
            self.rejected_inputs = np.zeros(n, dtype=np.int64)
            self.dropouts = np.zeros(n, dtype=np.int64)
            self._next_due_s = -math.inf
            return
        for i in np.flatnonzero(rows) if rows.dtype == bool else rows:
            self._rng[i] = np.random.default_rng(self.seeds[i])
            self._drift_rng[i] = np.random.default_rng([self.seeds[i], 1])
        self._draw[rows] = self._BLOCK
        self._started[rows] = False
        self._last_t_s[rows] = -math.inf
        self._next_index[rows] = 0
        self._next_due_s = -math.inf
        self.drift_deg[rows] = 0.0
        self.rejected_inputs[rows] = 0
        self.dropouts[rows] = 0

    def raw_angles_deg(self, specific_force_m_s2: np.ndarray) -> np.ndarray:
        """Instantaneous [theta_x, theta_y] (N, 2) from specific forces (N, 3)."""
        f = self._forces(specific_force_m_s2)
        theta_deg = np.empty((self.n, 2))
        kernels.raw_angles(self._axes, f, self._inv_g, theta_deg)
        return theta_deg

    def update(self, t_s: float, specific_force_m_s2: np.ndarray) -> np.ndarray:
        """Feed one accelerometer sample per row; returns (N, 2) deg, NaN where none is due.

        Output samples fall on the grid t0 + k / rate_hz (t0 = a row's first input). A row
        gets NaN between samples, on a dropout, and for a non-finite input (which is also
        not fed to its filter). A time stamp going backwards restarts that row.
        """
        f = self._forces(specific_force_m_s2)
        t_s, ok = float(t_s), self._ok
        n_ok, n_back = kernels.accept(t_s, f, self._last_t_s, ok)
        if n_ok < self.n:
            self.rejected_inputs += ~ok
            if n_ok == 0:
                return self._none
        if n_back:  # some row's time went backwards: restart those rows
            self.reset(np.flatnonzero(ok & (t_s < self._last_t_s)))
        if kernels.filter_rows(
            t_s, f, ok, self._axes, self._inv_g, self._tau_s, self.filtered_deg,
            self._last_t_s, self._started, self._t0_s, self._last_sample_s,
        ) or n_ok < self.n:  # fmt: skip
            self._next_due_s = -math.inf  # a new grid, or a row left behind: check them all
        if t_s < self._next_due_s:  # no row's grid point has come yet
            return self._none
        n_due, self._next_due_s = kernels.due_rows(
            t_s, ok, self._t0_s, self._period_s, self._next_index, self._due
        )
        if n_due == 0:
            return self._none
        return self._sample(t_s)

    def _forces(self, specific_force_m_s2: np.ndarray) -> np.ndarray:
        """(N, 3) float64 in C order, as the kernels index it (they check no bounds)."""
        f = np.ascontiguousarray(specific_force_m_s2, dtype=float)
        if f.shape != (self.n, 3):
            raise ValueError(f"need specific forces of shape ({self.n}, 3), got {f.shape}")
        return f

    def _sample(self, t_s: float) -> np.ndarray:
        out = np.full((self.n, 2), math.nan)
        while kernels.sample_rows(
            t_s, self._due, self.filtered_deg, self._bias, self._noise_std, self._range,
            self._resolution, self._dropout, self._drift, self._noise, self._uniform,
            self._walk, self._draw, self.drift_deg, self._last_sample_s, self.dropouts, out,
        ) < 0:  # fmt: skip
            for i in np.flatnonzero(self._due & (self._draw == self._BLOCK)):
                self._noise[i] = self._rng[i].normal(0.0, 1.0, (self._BLOCK, 2))
                self._uniform[i] = self._rng[i].random(self._BLOCK)
                if self._drift[i] > 0.0:
                    self._walk[i] = self._drift_rng[i].normal(0.0, 1.0, (self._BLOCK, 2))
                self._draw[i] = 0
        return out


def compile_kernels() -> None:
    """Compile the signal chain's kernels, or load them from numba's disk cache: a batch
    fed until it samples, through a dropout, a rejected input and a restart. `make venv`
    runs it, and the sensor node before rclpy starts (NodeSpec.prepare), so that loading
    them does not delay a stop."""
    batch = InclinometerBatch(
        [InclinometerParams(dropout_probability=0.5), InclinometerParams(resolution_deg=0.0)],
        [0, 1],
        [SensorErrors(), SensorErrors(drift_deg_per_sqrt_s=0.01)],
    )
    g = np.array([[0.0, 0.0, 9.81], [0.1, 0.0, 9.8]])
    for t_s in (0.0, 0.05, 0.1, 0.02):
        batch.update(t_s, g)
    batch.update(0.2, np.array([[math.nan, 0.0, 9.81], [0.0, 0.0, 9.81]]))
    batch.raw_angles_deg(g)


class Inclinometer:
    """Stateful model of one sensor pair; deterministic for a given seed (N = 1 batch)."""

    def __init__(
        self, params: InclinometerParams, seed: int = 0, errors: SensorErrors | None = None
    ) -> None:
        self.params = params
        self.errors = errors or SensorErrors()
        self._batch = InclinometerBatch([params], [seed], [self.errors])

    def reset(self) -> None:
        """Forget the filter state and the sample clock; re-seed the noise."""
        self._batch.reset()

    @property
    def rejected_inputs(self) -> int:
        return int(self._batch.rejected_inputs[0])

    @property
    def dropouts(self) -> int:
        return int(self._batch.dropouts[0])

    def raw_angles_deg(self, specific_force_m_s2: np.ndarray) -> np.ndarray:
        """Instantaneous [theta_x, theta_y] from specific force: asin(s_k . f / g)."""
        f = np.asarray(specific_force_m_s2, dtype=float).reshape(1, 3)
        theta_deg: np.ndarray = self._batch.raw_angles_deg(f)[0]
        return theta_deg

    def update(self, t_s: float, specific_force_m_s2: np.ndarray) -> np.ndarray | None:
        """Feed one accelerometer sample; returns [theta_x, theta_y] in deg when one is due.

        Output samples fall on the grid t0 + k / rate_hz (t0 = first input). Returns None
        between samples, on a dropout, and for a non-finite input (which is also not fed
        to the filter). A time stamp going backwards restarts the model.
        """
        if len(specific_force_m_s2) != 3:
            self._batch.rejected_inputs[0] += 1
            return None
        f = np.asarray(specific_force_m_s2, dtype=float).reshape(1, 3)
        out = self._batch.update(float(t_s), f)[0]
        return None if math.isnan(out[0]) else out
