"""Two single-axis accelerometer inclinometers on the payload's diagonals (no ROS).

Each sensor reads asin(e_k . f / g) of the specific force f at its mount, so any
acceleration of the mount shows up as tilt. The sensor along diagonal D1 (C->A) reads
theta_y, the one along D2 (D->B) reads theta_x. Signal chain per axis: internal
first-order low-pass (run at the input rate), sampling at ``rate_hz``, bias, white noise,
saturation, quantisation (kept within the range), optional dropout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

# Samples closer than this to the output grid count as on it (float time stamps).
_TIME_TOL_S = 1e-6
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


class Inclinometer:
    """Stateful model of the sensor pair; deterministic for a given seed.

    The per-sample path uses plain floats: it runs at the physics rate in the lockstep
    loop, where numpy's small-array overhead would dominate.
    """

    _BLOCK = 256  # random draws are made in blocks, consumed one sample at a time

    def __init__(self, params: InclinometerParams, seed: int = 0) -> None:
        self.params = params
        self._seed = int(seed)
        d = math.hypot(params.half_length_m, params.half_width_m)
        self._a, self._b = params.half_length_m / d, params.half_width_m / d
        self._tau_s = 1.0 / (2.0 * math.pi * params.lowpass_hz)
        self._period_s = 1.0 / params.rate_hz
        self.reset()

    def reset(self) -> None:
        """Forget the filter state and the sample clock; re-seed the noise."""
        self._rng = np.random.default_rng(self._seed)
        self._draw = self._BLOCK
        self._filtered: list[float] | None = None  # [theta_x, theta_y] deg
        self._last_t_s = -math.inf
        self._t0_s = 0.0
        self._next_index = 0
        self.rejected_inputs = 0
        self.dropouts = 0

    def raw_angles_deg(self, specific_force_m_s2: np.ndarray) -> np.ndarray:
        """Instantaneous [theta_x, theta_y] from specific force: asin(e_k . f / g)."""
        fx, fy, _ = (float(v) for v in specific_force_m_s2)
        return np.array(self._raw(fx, fy))

    def _raw(self, fx: float, fy: float) -> tuple[float, float]:
        # theta_x along D2 = (-a, b), theta_y along D1 = (a, b).
        g = self.params.gravity_m_s2
        sx = min(max((-self._a * fx + self._b * fy) / g, -1.0), 1.0)
        sy = min(max((self._a * fx + self._b * fy) / g, -1.0), 1.0)
        return math.degrees(math.asin(sx)), math.degrees(math.asin(sy))

    def update(self, t_s: float, specific_force_m_s2: np.ndarray) -> np.ndarray | None:
        """Feed one accelerometer sample; returns [theta_x, theta_y] in deg when one is due.

        Output samples fall on the grid t0 + k / rate_hz (t0 = first input). Returns None
        between samples, on a dropout, and for a non-finite input (which is also not fed
        to the filter). A time stamp going backwards restarts the model.
        """
        if len(specific_force_m_s2) != 3:
            self.rejected_inputs += 1
            return None
        fx, fy, fz = (float(v) for v in specific_force_m_s2)
        if not all(math.isfinite(v) for v in (fx, fy, fz, t_s)):
            self.rejected_inputs += 1
            return None
        if t_s < self._last_t_s:
            self.reset()
        raw = self._raw(fx, fy)
        if self._filtered is None:
            self._filtered = list(raw)  # start settled, no start-up transient
            self._t0_s = t_s
        else:
            # Exact discretisation of the first-order low-pass over the actual interval.
            k = 1.0 - math.exp(-(t_s - self._last_t_s) / self._tau_s)
            filt = self._filtered
            filt[0] += k * (raw[0] - filt[0])
            filt[1] += k * (raw[1] - filt[1])
        self._last_t_s = t_s
        if t_s < self._t0_s + self._next_index * self._period_s - _TIME_TOL_S:
            return None
        # Skip grid points that passed without an input (input slower than the output rate).
        self._next_index = int((t_s - self._t0_s + _TIME_TOL_S) / self._period_s) + 1
        return self._sample()

    def _sample(self) -> np.ndarray | None:
        p = self.params
        if self._draw == self._BLOCK:
            self._noise = self._rng.normal(0.0, 1.0, (self._BLOCK, 2)).tolist()
            self._uniform = self._rng.random(self._BLOCK).tolist()
            self._draw = 0
        # Noise and dropout are drawn every sample so the stream does not depend on dropouts.
        nx, ny = self._noise[self._draw]
        drop = self._uniform[self._draw] < p.dropout_probability
        self._draw += 1
        if drop:
            self.dropouts += 1
            return None
        r = p.range_deg
        out = [
            min(max(self._filtered[0] + p.bias_deg[0] + nx * p.noise_std_deg, -r), r),
            min(max(self._filtered[1] + p.bias_deg[1] + ny * p.noise_std_deg, -r), r),
        ]
        if p.resolution_deg > 0.0:  # saturated first, so v / resolution stays small
            step = p.resolution_deg
            out = [min(max(round(v / step) * step, -r), r) for v in out]
        return np.array(out)
