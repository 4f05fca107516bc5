"""Centre-of-sets type reduction (eqs 8-10): the fast exact kernel, Karnik-Mendel, brute force.

For one output the type-reduced interval is [y_l, y_r] with

    y_l = min over f in [f_lower, f_upper] of sum(f w_lower) / sum(f)
    y_r = max over f in [f_lower, f_upper] of sum(f w_upper) / sum(f).

The optimum lies at a switch point: for y_l the rules with the smallest weights fire at their
upper bound and the rest at their lower bound (eq 9), for y_r the rules with the largest
weights fire high (eq 10). Since y_r(w) = -y_l(-w), every end is a left end of its *signed*
weights [w_lower; -w_upper]. Karnik-Mendel (the paper's Appendix) finds the switch point by
iteration. The fast kernel evaluates *every* switch point instead: candidate c of an end lets
the c+1 smallest signed weights fire high, so its numerator and denominator are prefix sums
along the ascending order, and the min over the M candidates is the exact answer, with no
iteration and no tolerance. A trained network's weights, and so the orders, are fixed: they
are sorted once, when the kernel is built.

Arrays are rule-major inside the kernel, (M, ..., N) with N inputs last, so every step is a
vectorised operation over the batch. Batches of _MATMUL_BELOW and more take the prefix sums
row by row (O(M) per end); smaller ones, where numpy's per-call cost dominates, one matrix
product with the candidate sets (O(M^2) per end, fewer calls).
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import product

import numpy as np

_MATMUL_BELOW = 128  # batches smaller than this use the matrix form (fewer numpy calls)


def signed_ends(weights_lower: np.ndarray, weights_upper: np.ndarray) -> np.ndarray:
    """(E, M) signed weights of the interval ends: [w_lower; -w_upper], one row per end."""
    return np.concatenate([weights_lower, -weights_upper], axis=1).T


@dataclass(frozen=True, eq=False)
class SwitchKernel:
    """Exact type reduction for fixed consequent weights (M, n_outputs).

    Interval ends are ordered [left end of each output..., right end of each output...].
    """

    ends: np.ndarray  # (E, M) signed weights of each end
    orders: np.ndarray  # (E, M) ascending rule order of each end
    sorted_ends: np.ndarray  # (M, E, 1) the signed weights in that order, rule-major
    matrix: np.ndarray  # (2 M E, 2 M): candidate numerators, then denominators, from [f_lo; f_hi]
    n_outputs: int

    @classmethod
    def build(cls, weights_lower: np.ndarray, weights_upper: np.ndarray) -> SwitchKernel:
        n_rules, n_outputs = weights_lower.shape
        ends = signed_ends(weights_lower, weights_upper)
        orders = np.argsort(ends, axis=1, kind="stable")
        n_ends = ends.shape[0]
        # high[c, e, k]: rule k fires high in candidate c of end e (rank of k in order e <= c)
        ranks = np.argsort(orders, axis=1)  # (E, M)
        high = (ranks[None, :, :] <= np.arange(n_rules)[:, None, None]).astype(float)
        high = high.reshape(n_rules * n_ends, n_rules)
        weights = np.tile(ends, (n_rules, 1))  # row (c, e) -> weights of end e
        numerators = np.concatenate([weights * (1.0 - high), weights * high], axis=1)
        denominators = np.concatenate([1.0 - high, high], axis=1)
        matrix = np.concatenate([numerators, denominators])
        sorted_ends = np.take_along_axis(ends, orders, axis=1).T[:, :, None].copy()
        for array in (ends, orders, sorted_ends, matrix):
            array.setflags(write=False)
        return cls(ends, orders, sorted_ends, matrix, n_outputs)

    def candidates(self, firing: np.ndarray) -> np.ndarray:
        """Every candidate's signed value (M, E, N) for firing intervals ``firing`` (2, M, N).

        Denominators are at least the sum of the lower firings, which RuleGrid keeps positive
        (its coverage check): no candidate divides by zero.
        """
        n_ends, n_rules = self.ends.shape
        n = firing.shape[2]
        sums = self.matrix @ firing.reshape(2 * n_rules, n)
        half = n_rules * n_ends
        values: np.ndarray = (sums[:half] / sums[half:]).reshape(n_rules, n_ends, n)
        return values

    def signed_minimum(self, firing: np.ndarray) -> np.ndarray:
        """The optimum of every signed end (E, N): [y_l of each output; -y_r of each]."""
        if firing.shape[2] >= _MATMUL_BELOW:
            return self._prefix_minimum(firing)
        best: np.ndarray = self.candidates(firing).min(axis=0)
        return best

    def interval(self, firing: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Type-reduced interval ends (y_l, y_r), each (n_outputs, N)."""
        best = self.signed_minimum(firing)
        n = self.n_outputs
        return best[:n], -best[n:]

    def _prefix_minimum(self, firing: np.ndarray) -> np.ndarray:
        """The minimum over the candidates (E, N), walking them in order: candidate c adds the
        spread of rule c of each end's order to running sums that start from the all-lower
        firing. Rows of (E, N) stay in cache, which a (M, E, N) candidate array does not."""
        f_lower = firing[0]
        spread = firing[1] - f_lower
        num = self.ends @ f_lower  # (E, N)
        den = np.repeat(f_lower.sum(axis=0)[None], num.shape[0], axis=0)
        row, ratio = np.empty_like(num), np.empty_like(num)
        best: np.ndarray = np.full_like(num, np.inf)
        for c in range(self.orders.shape[1]):
            np.take(spread, self.orders[:, c], axis=0, out=row, mode="clip")
            den += row
            row *= self.sorted_ends[c]
            num += row
            np.divide(num, den, out=ratio)
            np.minimum(best, ratio, out=best)
        return best

    def switch_sets(self, firing: np.ndarray) -> np.ndarray:
        """Which rules fire at their upper bound at each end's optimum, bool (N, E, M).

        These are the deltas of eqs 9-10 (delta for left ends, 1 - delta-bar for right ends).
        """
        best = self.candidates(firing).argmin(axis=0)  # (E, N)
        ranks = np.argsort(self.orders, axis=1)  # (E, M)
        upper: np.ndarray = (ranks[:, None, :] <= best[:, :, None]).transpose(1, 0, 2)
        return upper


def karnik_mendel(
    f_lower: np.ndarray, f_upper: np.ndarray, weights: np.ndarray, *, right: bool
) -> tuple[float, int]:
    """One interval end by the Karnik-Mendel iteration of the paper's Appendix, one input.

    Returns the end value and the switch point L (rules 1..L of the ascending weight order
    fire high for the left end, low for the right end). The Appendix prints the bracket test
    of step 2 with partial-sum ratios and w-bar in Algorithm 1; we use Mendel's standard form,
    which both algorithms intend: find L with w_(L) <= y <= w_(L+1).
    """
    order = np.argsort(weights, kind="stable")
    w = weights[order]
    lo = f_lower[order]
    hi = f_upper[order]
    mid = 0.5 * (lo + hi)
    y = float(mid @ w / mid.sum())
    n_rules = w.size
    switch = -1
    for _ in range(n_rules + 1):  # KM converges in at most M iterations
        new_switch = int(np.clip(np.searchsorted(w, y, side="right"), 1, n_rules - 1))
        if new_switch == switch:
            break
        switch = new_switch
        first, rest = (lo, hi) if right else (hi, lo)
        g = np.concatenate([first[:switch], rest[switch:]])
        y = float(g @ w / g.sum())
    return y, switch


def brute_force_interval(
    f_lower: np.ndarray, f_upper: np.ndarray, w_lower: np.ndarray, w_upper: np.ndarray
) -> tuple[float, float]:
    """Reference interval of one output over every vertex of the firing box (2^M of them).

    The centroid is a ratio of linear functions of f, so its extremes over the box lie at
    vertices. Only for small M: tests compare the other methods against it.
    """
    best_left, best_right = np.inf, -np.inf
    for choice in product((False, True), repeat=f_lower.size):
        f = np.where(choice, f_upper, f_lower)
        total = f.sum()
        if total <= 0.0:
            continue
        best_left = min(best_left, float(f @ w_lower / total))
        best_right = max(best_right, float(f @ w_upper / total))
    return best_left, best_right
