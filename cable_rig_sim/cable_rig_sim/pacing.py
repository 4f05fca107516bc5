"""Pacing the rig on the wall clock (pure): how many steps a timer tick owes, and the
real-time factor achieved.

A timer callback costs the executor far more than a physics step, so fast runs take several
steps per tick: ``StepPacer`` counts the steps the wall clock owes since the pace started
(each one still publishes every topic, stamped with its own simulated time), with ticks no
shorter than ``MIN_TICK_S``. Asked for more than the machine holds, the ticks simply run
late: ``PaceMeter`` turns (wall time, simulated time) pairs into the achieved factor of the
last complete window, and says when it stays more than ``tolerance`` below the request.
"""

from __future__ import annotations

import math

WINDOW_S = 2.0  # wall seconds per estimate: long enough to average out timer jitter
TOLERANCE = 0.10  # "behind": achieved below (1 - tolerance) x requested
MIN_TICK_S = 0.005  # wall seconds between ticks at least: rclpy costs about 1.5 ms per callback
MAX_DEBT_S = 0.1  # a tick catches up at most this much wall time's steps; older debt is dropped
MAX_TICK_STEPS = 100  # and at most this many (tens of ms): the node answers in between


def _checked_factor(factor: float) -> float:
    if not (math.isfinite(factor) and factor > 0):
        raise ValueError(f"real-time factor must be a number > 0, got {factor}")
    return factor


class StepPacer:
    """Physics steps due at each wall-clock tick for ``factor`` x real time, steps of dt_s.

    The tick period is dt_s / factor, but at least MIN_TICK_S. A tick owes the steps the
    wall clock has run since the pace started, less those done; when the machine falls
    further behind than MAX_DEBT_S of wall time (or MAX_TICK_STEPS steps), the older debt
    is forgotten (it would only make the rig race later) and PaceMeter says that the rig
    is behind.
    """

    def __init__(self, factor: float, dt_s: float) -> None:
        if not (math.isfinite(dt_s) and dt_s > 0):
            raise ValueError(f"dt_s must be a number > 0, got {dt_s}")
        self.dt_s = dt_s
        self.restart(factor)

    def restart(self, factor: float) -> None:
        """A new factor: the pace starts again at the next tick."""
        self.factor = _checked_factor(factor)
        self.period_s = max(self.dt_s / factor, MIN_TICK_S)
        self.max_steps = min(max(1, math.floor(MAX_DEBT_S * factor / self.dt_s)), MAX_TICK_STEPS)
        self._start_s: float | None = None
        self._done = 0

    def due(self, wall_s: float) -> int:
        """Steps to take at a tick at wall time ``wall_s`` (monotonic), counted as done."""
        if self._start_s is None:
            self._start_s, self._done = wall_s, 1
            return 1
        owed = math.floor((wall_s - self._start_s) * self.factor / self.dt_s + 1e-9) + 1
        steps = owed - self._done
        if steps > self.max_steps:  # too far behind: forget the older debt
            self._start_s += (steps - self.max_steps) * self.dt_s / self.factor
            steps = self.max_steps
        steps = max(steps, 0)
        self._done += steps
        return steps


class PaceMeter:
    """Achieved simulated seconds per wall second, one estimate per ``window_s`` of wall time."""

    def __init__(self, requested: float, window_s: float = WINDOW_S) -> None:
        if not (math.isfinite(window_s) and window_s > 0):
            raise ValueError(f"window_s must be a number > 0, got {window_s}")
        self.window_s = window_s
        self.restart(requested)

    def restart(self, requested: float) -> None:
        """A new request (or a jump of simulated time): forget the old estimate."""
        self.requested = _checked_factor(requested)
        self.achieved: float | None = None  # None until one window is complete
        self._start: tuple[float, float] | None = None  # (wall_s, sim_s) at the window's start

    def record(self, wall_s: float, sim_s: float) -> bool:
        """Steps done by wall time ``wall_s`` (monotonic), simulated time now ``sim_s``;
        True when this completes a window (a new ``achieved``)."""
        if self._start is None:
            self._start = (wall_s, sim_s)
            return False
        wall0, sim0 = self._start
        if wall_s - wall0 < self.window_s:
            return False
        self.achieved = (sim_s - sim0) / (wall_s - wall0)
        self._start = (wall_s, sim_s)
        return True

    @property
    def behind(self) -> bool:
        """The last complete window ran more than TOLERANCE below the requested factor."""
        return self.achieved is not None and self.achieved < (1.0 - TOLERANCE) * self.requested
