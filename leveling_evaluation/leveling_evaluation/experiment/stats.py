"""Paired comparison statistics of a study: the Fig 8 spread, bootstrap intervals, Wilson.

The Fig 8 statistic of one network over a set of runs is the across-run standard deviation
of the true tilt at each sample time and axis (ddof 1), averaged over time and both axes;
with several start angles (strata) it is taken within each start and averaged over starts,
as in the paper's protocol (`paper.summarise`). T2FNN and T1FNN runs come in pairs that saw
the same payload, start, noise and gusts, so every interval here resamples pairs: the
bootstrap draws, within each stratum, as many pair indices with replacement as the stratum
holds, and the same draw serves both networks and every statistic of a condition.
Intervals are percentile intervals of the bootstrap replicates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TypedDict

import numpy as np

Z95 = 1.959963984540054  # standard normal quantile of 0.975
# Student's t quantiles of 0.975 for 1..10 degrees of freedom (tables): few sessions.
_T975 = (12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228)
T_INTERVAL_MAX_VALUES = len(_T975) + 1  # what `t_interval` takes at most
VERDICTS = ("T2FNN more consistent", "T2FNN less consistent", "indistinguishable")


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (95 % by default)."""
    if n <= 0 or not 0 <= successes <= n:
        raise ValueError(f"need 0 <= successes <= n and n > 0, got {successes} of {n}")
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1.0 - p) / n + z * z / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def strata_indices(strata: np.ndarray) -> list[np.ndarray]:
    """Row indices of each stratum label, labels in sorted order."""
    return [np.flatnonzero(strata == s) for s in np.unique(strata)]


def spread(x: np.ndarray, strata: np.ndarray) -> float:
    """The Fig 8 statistic of x (N, ...): across-run STD (ddof 1) within each stratum,
    averaged over the trailing axes, then over strata."""
    return float(np.mean([x[rows].std(axis=0, ddof=1).mean() for rows in strata_indices(strata)]))


@dataclass(frozen=True)
class Resamples:
    """Bootstrap draws of pair indices, stratum by stratum: ``draws[s]`` is (B, n_s) indices
    into ``rows[s]``; ``counts[s]`` (B, n_s) says how often each pair appears in each
    replicate."""

    rows: list[np.ndarray]
    draws: list[np.ndarray]
    counts: list[np.ndarray]

    @property
    def n_boot(self) -> int:
        return self.draws[0].shape[0]


def resample(strata: np.ndarray, n_boot: int, rng: np.random.Generator) -> Resamples:
    """Stratified bootstrap draws of pairs (same draws for both networks)."""
    rows = strata_indices(strata)
    draws = [rng.integers(0, r.size, size=(n_boot, r.size)) for r in rows]
    counts = []
    for r, draw in zip(rows, draws, strict=True):
        flat = (draw + r.size * np.arange(n_boot)[:, None]).ravel()
        counts.append(np.bincount(flat, minlength=n_boot * r.size).reshape(n_boot, r.size) * 1.0)
    return Resamples(rows, draws, counts)


def boot_spread(x: np.ndarray, res: Resamples) -> np.ndarray:
    """(B,) the Fig 8 statistic of x (N, ...) in every bootstrap replicate, from weighted
    sums rather than B copies of the data (equal to `spread` on the resampled rows)."""
    per_stratum = []
    for s, rows in enumerate(res.rows):
        n = rows.size
        xs = x[rows].reshape(n, -1)
        xs = xs - xs.mean(axis=0)  # shift-invariant; keeps the sums well conditioned
        c = res.counts[s]
        s1, s2 = c @ xs, c @ (xs * xs)
        var = np.maximum(s2 - s1 * s1 / n, 0.0) / (n - 1)
        per_stratum.append(np.sqrt(var).mean(axis=1))
    return np.mean(per_stratum, axis=0)


def boot_mean(x: np.ndarray, res: Resamples) -> np.ndarray:
    """(B,) the mean of x (N,) over all pairs in every replicate."""
    total = sum(c @ x[rows] for c, rows in zip(res.counts, res.rows, strict=True))
    return total / sum(rows.size for rows in res.rows)


class Interval(TypedDict):
    """An estimate with its 95 % interval, as the results documents hold it."""

    estimate: float
    ci95: list[float]


def interval(estimate: float, replicates: np.ndarray) -> Interval:
    """{"estimate", "ci95"}: the percentile interval of the finite replicates."""
    finite = replicates[np.isfinite(replicates)]
    lo, hi = np.percentile(finite, [2.5, 97.5]) if finite.size else (math.nan, math.nan)
    return {"estimate": float(estimate), "ci95": [float(lo), float(hi)]}


def t_interval(values: np.ndarray) -> Interval:
    """The mean of a few independent estimates with its 95 % Student t interval.

    Raises:
        ValueError: fewer than 2 or more than 11 values (the table's range).
    """
    n = len(values)
    if not 2 <= n <= T_INTERVAL_MAX_VALUES:
        raise ValueError(f"a t interval here takes 2 to {T_INTERVAL_MAX_VALUES} values, got {n}")
    mean = float(np.mean(values))
    half = _T975[n - 2] * float(np.std(values, ddof=1)) / math.sqrt(n)
    return {"estimate": mean, "ci95": [mean - half, mean + half]}


def ratio(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    """num / den with nan where den is 0 (a replicate of identical runs)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(den > 0, num / np.where(den > 0, den, 1.0), np.nan)


def scalar_ratio(num: float, den: float) -> float:
    """`ratio` of two numbers."""
    return float(ratio(np.array(num), np.array(den)))


def verdict(ci95: list[float]) -> str:
    """The T2-versus-T1 consistency verdict decided by the ratio's interval alone."""
    lo, hi = ci95
    if hi < 1.0:
        return VERDICTS[0]
    if lo > 1.0:
        return VERDICTS[1]
    return VERDICTS[2]
