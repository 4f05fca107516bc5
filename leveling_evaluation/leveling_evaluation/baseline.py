"""The classical baseline: a PI controller on the crossed axes, tuned for the same actuators.

From the rig's statics the tilt follows the units through a static crossed gain,
theta_y = (u_x - u_x*) / K and theta_x = (u_y - u_y*) / K with K about 10 mm/deg. An
integrator on each crossed axis then gives a first-order loop with time constant K / K_i;
K_i = 5 mm/(deg s) puts it at 2 s, well below the 1.8 Hz rocking that the 0.5 s angle
average (the same as the fuzzy policy's) suppresses. A proportional term does not help:
with K_p = 1 mm/deg the deep-CoG payloads (K about 13 mm/deg) limit-cycle at +-0.3 deg,
because every jump of the command restarts the rocking, so K_p defaults to 0. Anti-windup:
the command is kept within one second of travel of the units (they cannot follow faster)
and the integrator is back-calculated from it. Safety as the policy: non-finite samples
are rejected, outside +-6 deg it stops the units and latches.

N controllers step at once as arrays (rows never depend on one another), as the
fuzzy policies do, so the batched engine (episodes.simulate) runs the baseline too; like
them, a row decides on a new sample in the step after it, one per ``period_s`` on average
and at least half a period apart (the policy's `DecisionLimit`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from leveling_controller.policy import DecisionLimit, MovingAverage

__all__ = ["CrossedPI", "PIConfig", "PIDecision"]

_RUNNING, _FAULT = 0, 1


@dataclass(frozen=True)
class PIConfig:
    kp_mm_per_deg: float = 0.0
    ki_mm_per_deg_s: float = 5.0
    filter_window_s: float = 0.5
    speed_limit_mm_s: float = 10.0
    lead_s: float = 1.0
    stroke_mm: float = 150.0
    fault_limit_deg: float = 6.0


@dataclass(frozen=True)
class PIDecision:
    """One control step of N controllers: targets (N, 2) in m to send now (NaN: none)."""

    target_m: np.ndarray


class CrossedPI:
    """N PI controllers on the crossed axes: unit x acts on theta_y, unit y on theta_x,
    both negatively. The interface of `PolicyBatch` that episodes use."""

    def __init__(self, n: int, config: PIConfig | None = None, period_s: float = 0.0) -> None:
        self.config = cfg = config or PIConfig()
        window = np.full(n, cfg.filter_window_s)
        self._average = MovingAverage(window, window)
        self._integral_mm = np.zeros((n, 2))
        self._last_s = np.full(n, math.nan)  # NaN: the integrator is not started yet
        self._state = np.full(n, _RUNNING)
        self._fresh = np.zeros(n, dtype=bool)
        self._limit = DecisionLimit(n, period_s)

    def add_samples(self, t_s: float, theta_deg: np.ndarray, present: np.ndarray) -> np.ndarray:
        """Take [theta_x, theta_y] (N, 2) in deg where ``present``; returns used (N,)."""
        use: np.ndarray = present & np.isfinite(theta_deg).all(axis=1) & (self._state != _FAULT)
        if use.any():
            self._average.add(use, t_s, theta_deg)
            self._fresh |= use
        return use

    def step(
        self,
        t_s: float,
        unit_pos_m: np.ndarray,
        pos_ok: np.ndarray,
        rows: np.ndarray | None = None,
    ) -> PIDecision:
        """One control step at t_s with the unit positions (N, 2) in m (always known here:
        ``pos_ok`` is the policy's argument, unused), of the rows of the mask ``rows``
        (default all)."""
        cfg = self.config
        target = np.full(unit_pos_m.shape, math.nan)
        due = self._limit.due(t_s)
        go = (self._state != _FAULT) & self._fresh & self._average.warm(t_s) & due
        if rows is not None:
            go &= rows
        if not go.any():
            return PIDecision(target)
        self._fresh &= ~go
        self._limit.decided(t_s, go)
        pos_mm = unit_pos_m * 1e3
        theta = self._average.mean()
        worst = np.max(np.abs(np.where(go[:, None], theta, 0.0)), axis=1)
        fault = go & (worst > cfg.fault_limit_deg)
        self._state[fault] = _FAULT
        target[fault] = pos_mm[fault] * 1e-3
        act = go & ~fault
        first = act & np.isnan(self._last_s)
        self._integral_mm[first] = pos_mm[first]
        self._last_s[first] = t_s
        dt = t_s - self._last_s[act]
        self._last_s[act] = t_s
        error = theta[act][:, ::-1]  # unit x corrects theta_y, unit y theta_x
        integral = self._integral_mm[act] - cfg.ki_mm_per_deg_s * error * dt[:, None]
        command = integral - cfg.kp_mm_per_deg * error
        lead = cfg.speed_limit_mm_s * cfg.lead_s
        here = pos_mm[act]
        limited = np.clip(command, here - lead, here + lead)
        limited = np.clip(limited, -cfg.stroke_mm, cfg.stroke_mm)
        self._integral_mm[act] = limited + cfg.kp_mm_per_deg * error  # back-calculation
        target[act] = limited * 1e-3
        return PIDecision(target)
