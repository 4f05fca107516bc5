"""Gaussian interval type-2 fuzzy sets with a fixed mean and an uncertain width (eqs 3-4)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class InputSets:
    """The fuzzy partition of one input: Gaussian sets with widths in [sigma_lower, sigma_upper].

    The lower membership function uses the narrower width (eq 3), the upper one the wider
    (eq 4). A type-1 partition is the special case sigma_lower == sigma_upper.
    Inputs outside ``universe_deg`` are clamped to it: the network's output saturates at the
    edge of the range it was designed and trained for, and no firing can underflow to zero.
    """

    name: str
    labels: tuple[str, ...]
    centres_deg: np.ndarray
    sigma_lower_deg: np.ndarray
    sigma_upper_deg: np.ndarray
    universe_deg: tuple[float, float]

    def __post_init__(self) -> None:
        centres = _vector(self.centres_deg, f"{self.name}.centres_deg")
        lower = _vector(self.sigma_lower_deg, f"{self.name}.sigma_lower_deg")
        upper = _vector(self.sigma_upper_deg, f"{self.name}.sigma_upper_deg")
        n_sets = centres.size
        if n_sets == 0 or lower.size != n_sets or upper.size != n_sets:
            raise ValueError(
                f"input {self.name!r}: centres, sigma_lower and sigma_upper need the same "
                f"non-zero length, got {centres.size}, {lower.size}, {upper.size}"
            )
        if len(self.labels) != n_sets:
            raise ValueError(f"input {self.name!r}: {n_sets} sets need {n_sets} labels")
        if np.any(lower <= 0) or np.any(upper < lower):
            raise ValueError(f"input {self.name!r}: need 0 < sigma_lower <= sigma_upper")
        lo, hi = (float(v) for v in self.universe_deg)
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise ValueError(f"input {self.name!r}: universe_deg must be finite with lo < hi")
        for field, value in (
            ("centres_deg", centres),
            ("sigma_lower_deg", lower),
            ("sigma_upper_deg", upper),
        ):
            value.setflags(write=False)
            object.__setattr__(self, field, value)
        object.__setattr__(self, "labels", tuple(str(label) for label in self.labels))
        object.__setattr__(self, "universe_deg", (lo, hi))

    @property
    def n_sets(self) -> int:
        return int(self.centres_deg.size)

    def log_memberships(self, theta_deg: np.ndarray, sigma_deg: np.ndarray) -> np.ndarray:
        """Log membership grades, shape (N, n_sets), of clamped inputs ``theta_deg`` (N,)."""
        z = (theta_deg[:, None] - self.centres_deg) / sigma_deg
        log_mu: np.ndarray = -0.5 * z * z
        return log_mu


def _vector(value: object, field: str) -> np.ndarray:
    array = np.array(value, dtype=float).reshape(-1)
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{field} must be finite")
    return array
