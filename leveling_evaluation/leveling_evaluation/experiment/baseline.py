"""The classical baseline: a PI controller on the crossed axes, tuned for the same actuators.

From the rig's statics the tilt follows the units through a static crossed gain,
theta_y = (u_x - u_x*) / K and theta_x = (u_y - u_y*) / K with K about 10 mm/deg. An
integrator on each crossed axis then gives a first-order loop with time constant K / K_i;
K_i = 5 mm/(deg s) puts it at 2 s, well below the 1.8 Hz rocking that the 0.5 s angle
average (the same as the fuzzy policy's) suppresses. A proportional term does not help:
with K_p = 1 mm/deg the deep-CoG payloads (K about 13 mm/deg) limit-cycle at +-0.3 deg,
because every jump of the command restarts the rocking, so K_p defaults to 0. Anti-windup: the command is kept within one second of travel of the units (they
cannot follow faster) and the integrator is back-calculated from it. Safety as the policy:
non-finite samples are rejected, outside +-6 deg it stops the units and latches.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from leveling_controller.policy import Decision, MovingAverage, State


@dataclass(frozen=True)
class PIConfig:
    kp_mm_per_deg: float = 0.0
    ki_mm_per_deg_s: float = 5.0
    filter_window_s: float = 0.5
    speed_limit_mm_s: float = 10.0
    lead_s: float = 1.0
    stroke_mm: float = 150.0
    fault_limit_deg: float = 6.0


class CrossedPI:
    """PI on the crossed axes: unit x acts on theta_y, unit y on theta_x, both negatively."""

    def __init__(self, config: PIConfig | None = None) -> None:
        self.config = config or PIConfig()
        self._filter = MovingAverage(self.config.filter_window_s, self.config.filter_window_s)
        self._integral_mm: np.ndarray | None = None
        self._last_s: float | None = None
        self._state = State.HOLD
        self._fresh = False

    def add_sample(self, t_s: float, theta_deg: object) -> bool:
        theta = np.asarray(theta_deg, dtype=float).reshape(2)
        if not np.all(np.isfinite(theta)) or self._state is State.FAULT:
            return False
        self._filter.add(t_s, theta)
        self._fresh = True
        return True

    def step(self, t_s: float, unit_pos_m: object) -> Decision:
        cfg = self.config
        pos_mm = np.asarray(unit_pos_m, dtype=float).reshape(2) * 1e3
        if self._state is State.FAULT or not self._fresh or not self._filter.warm(t_s):
            return Decision(None, self._state, "waiting")
        self._fresh = False
        theta = self._filter.mean()
        if float(np.max(np.abs(theta))) > cfg.fault_limit_deg:
            self._state = State.FAULT
            return Decision(pos_mm * 1e-3, self._state, "tilt outside the range")
        if self._integral_mm is None:
            self._integral_mm = pos_mm.copy()
            self._last_s = t_s
        dt = t_s - (self._last_s if self._last_s is not None else t_s)
        self._last_s = t_s
        error = theta[::-1]  # unit x corrects theta_y, unit y theta_x
        self._integral_mm -= cfg.ki_mm_per_deg_s * error * dt
        command = self._integral_mm - cfg.kp_mm_per_deg * error
        lead = cfg.speed_limit_mm_s * cfg.lead_s
        limited = np.clip(command, pos_mm - lead, pos_mm + lead)
        limited = np.clip(limited, -cfg.stroke_mm, cfg.stroke_mm)
        self._integral_mm = limited + cfg.kp_mm_per_deg * error  # back-calculation
        self._state = State.LEVEL if float(np.max(np.abs(theta))) < 0.1 else State.LEVELING
        return Decision(limited * 1e-3, self._state, "PI", theta_filtered_deg=theta)
