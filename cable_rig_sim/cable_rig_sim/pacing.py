"""The real-time factor the rig achieves, measured over windows of wall time (pure).

Asked for more than the machine holds, the wall timer simply fires late: nothing else says
so. ``PaceMeter`` turns (wall time, simulated time) pairs into the achieved factor of the
last complete window, and says when it stays more than ``tolerance`` below the request.
"""

from __future__ import annotations

import math

WINDOW_S = 2.0  # wall seconds per estimate: long enough to average out timer jitter
TOLERANCE = 0.10  # "behind": achieved below (1 - tolerance) x requested


class PaceMeter:
    """Achieved simulated seconds per wall second, one estimate per ``window_s`` of wall time."""

    def __init__(self, requested: float, window_s: float = WINDOW_S) -> None:
        if not (math.isfinite(window_s) and window_s > 0):
            raise ValueError(f"window_s must be a number > 0, got {window_s}")
        self.window_s = window_s
        self.restart(requested)

    def restart(self, requested: float) -> None:
        """A new request (or a jump of simulated time): forget the old estimate."""
        if not (math.isfinite(requested) and requested > 0):
            raise ValueError(f"requested factor must be a number > 0, got {requested}")
        self.requested = requested
        self.achieved: float | None = None  # None until one window is complete
        self._start: tuple[float, float] | None = None  # (wall_s, sim_s) at the window's start

    def record(self, wall_s: float, sim_s: float) -> None:
        """One step done at wall time ``wall_s`` (monotonic) with simulated time ``sim_s``."""
        if self._start is None:
            self._start = (wall_s, sim_s)
            return
        wall0, sim0 = self._start
        if wall_s - wall0 >= self.window_s:
            self.achieved = (sim_s - sim0) / (wall_s - wall0)
            self._start = (wall_s, sim_s)

    @property
    def behind(self) -> bool:
        """The last complete window ran more than TOLERANCE below the requested factor."""
        return self.achieved is not None and self.achieved < (1.0 - TOLERANCE) * self.requested
