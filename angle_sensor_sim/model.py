"""Two single-axis accelerometer inclinometers on the payload's diagonals (no ROS).

Each sensor reads asin(e_k . f / g) of the specific force f at its mount, so any
acceleration of the mount shows up as tilt. The sensor along diagonal D1 (C->A) reads
theta_y, the one along D2 (D->B) reads theta_x. Signal chain per axis: internal
first-order low-pass (run at the input rate), sampling at ``rate_hz``, bias, white noise,
quantisation, saturation, optional dropout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

# Samples closer than this to the output grid count as on it (float time stamps).
_TIME_TOL_S = 1e-6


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
        for f in fields(self):
            v = getattr(self, f.name)
            values = v if isinstance(v, tuple) else (v,)
            if not all(isinstance(x, int | float) and math.isfinite(x) for x in values):
                raise ValueError(f"{f.name} must hold finite numbers, got {v!r}")
        for name in ("rate_hz", "lowpass_hz", "range_deg", "gravity_m_s2"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        for name in ("half_length_m", "half_width_m"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        for name in ("noise_std_deg", "resolution_deg"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if not 0.0 <= self.dropout_probability < 1.0:
            raise ValueError(
                f"dropout_probability must be in [0, 1), got {self.dropout_probability}"
            )
        if len(self.bias_deg) != 2:
            raise ValueError(f"bias_deg must be [theta_x, theta_y], got {self.bias_deg}")
        if self.range_deg > 90.0:
            raise ValueError(f"range_deg must be at most 90, got {self.range_deg}")


class Inclinometer:
    """Stateful model of the sensor pair; deterministic for a given seed."""

    def __init__(self, params: InclinometerParams, seed: int = 0) -> None:
        self.params = params
        self._seed = int(seed)
        d = math.hypot(params.half_length_m, params.half_width_m)
        a, b = params.half_length_m / d, params.half_width_m / d
        # Rows give [theta_x, theta_y]: theta_x along D2 = (-a, b), theta_y along D1 = (a, b).
        self._axes = np.array([[-a, b, 0.0], [a, b, 0.0]])
        self._tau_s = 1.0 / (2.0 * math.pi * params.lowpass_hz)
        self.reset()

    def reset(self) -> None:
        """Forget the filter state and the sample clock; re-seed the noise."""
        self._rng = np.random.default_rng(self._seed)
        self._filtered_deg: np.ndarray | None = None
        self._last_t_s: float | None = None
        self._t0_s: float | None = None
        self._next_index = 0
        self.rejected_inputs = 0
        self.dropouts = 0

    def raw_angles_deg(self, specific_force_m_s2: np.ndarray) -> np.ndarray:
        """Instantaneous [theta_x, theta_y] from specific force: asin(e_k . f / g)."""
        s = self._axes @ np.asarray(specific_force_m_s2, float) / self.params.gravity_m_s2
        return np.degrees(np.arcsin(np.clip(s, -1.0, 1.0)))

    def update(self, t_s: float, specific_force_m_s2: np.ndarray) -> np.ndarray | None:
        """Feed one accelerometer sample; returns [theta_x, theta_y] in deg when one is due.

        Output samples fall on the grid t0 + k / rate_hz (t0 = first input). Returns None
        between samples, on a dropout, and for a non-finite input (which is also not fed
        to the filter). A time stamp going backwards restarts the model.
        """
        f = np.asarray(specific_force_m_s2, float)
        if f.shape != (3,) or not np.all(np.isfinite(f)) or not math.isfinite(t_s):
            self.rejected_inputs += 1
            return None
        if self._last_t_s is not None and t_s < self._last_t_s:
            self.reset()
        raw = self.raw_angles_deg(f)
        if self._filtered_deg is None:
            self._filtered_deg = raw  # start settled, no start-up transient
            self._t0_s = t_s
        else:
            # Exact discretisation of the first-order low-pass over the actual interval.
            k = 1.0 - math.exp(-(t_s - self._last_t_s) / self._tau_s)
            self._filtered_deg = self._filtered_deg + k * (raw - self._filtered_deg)
        self._last_t_s = t_s
        period = 1.0 / self.params.rate_hz
        due = self._t0_s + self._next_index * period
        if t_s < due - _TIME_TOL_S:
            return None
        # Skip grid points that passed without an input (input slower than the output rate).
        self._next_index = int((t_s - self._t0_s + _TIME_TOL_S) / period) + 1
        return self._sample()

    def _sample(self) -> np.ndarray | None:
        p = self.params
        # Draw noise and the dropout every sample so the stream does not depend on dropouts.
        noise = self._rng.normal(0.0, 1.0, 2) * p.noise_std_deg
        drop = self._rng.random() < p.dropout_probability
        if drop:
            self.dropouts += 1
            return None
        value = self._filtered_deg + np.asarray(p.bias_deg) + noise
        if p.resolution_deg > 0.0:
            value = np.round(value / p.resolution_deg) * p.resolution_deg
        return np.clip(value, -p.range_deg, p.range_deg)
