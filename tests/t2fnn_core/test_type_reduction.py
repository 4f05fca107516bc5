"""Type reduction: the fast kernel and Karnik-Mendel against a brute-force reference."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from t2fnn_core.type_reduction import SwitchKernel, brute_force_interval, karnik_mendel


def random_system(rng: np.random.Generator, n_rules: int, n_outputs: int = 2):
    """Firing intervals with lower sums >= 1 (as RuleGrid scales them) and interval weights."""
    f_lower = rng.random(n_rules) * rng.random()
    f_lower /= max(f_lower.max(), 1e-3)  # largest lower firing is 1, as RuleGrid.firing gives
    f_upper = f_lower + rng.random(n_rules) * rng.choice([0.01, 1.0, 10.0])
    w_lower = rng.normal(size=(n_rules, n_outputs)) * 30
    w_upper = w_lower + rng.random((n_rules, n_outputs)) * rng.choice([0.0, 1.0, 40.0])
    return f_lower, f_upper, w_lower, w_upper


def kernel_interval(f_lower, f_upper, w_lower, w_upper, batch: int):
    """Kernel result for one firing repeated ``batch`` times (both code paths of the kernel)."""
    firing = np.repeat(np.stack([f_lower, f_upper])[:, :, None], batch, axis=2)
    lower, upper = SwitchKernel.build(w_lower, w_upper).interval(firing)
    return lower, upper


@pytest.mark.parametrize("batch", [1, 300])  # below and above the matrix-form threshold
def test_kernel_and_km_match_brute_force_on_random_systems(batch: int) -> None:
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(150):
        n_rules = int(rng.integers(1, 11))
        f_lo, f_hi, w_lo, w_hi = random_system(rng, n_rules)
        lower, upper = kernel_interval(f_lo, f_hi, w_lo, w_hi, batch)
        for z in range(2):
            ref_lo, ref_hi = brute_force_interval(f_lo, f_hi, w_lo[:, z], w_hi[:, z])
            assert np.all(np.abs(lower[z] - ref_lo) <= 1e-12 * max(1.0, abs(ref_lo)))
            assert np.all(np.abs(upper[z] - ref_hi) <= 1e-12 * max(1.0, abs(ref_hi)))
            if n_rules >= 2:
                km_lo, _ = karnik_mendel(f_lo, f_hi, w_lo[:, z], right=False)
                km_hi, _ = karnik_mendel(f_lo, f_hi, w_hi[:, z], right=True)
                worst = max(worst, abs(km_lo - ref_lo), abs(km_hi - ref_hi))
    assert worst <= 1e-12 * 100


@settings(max_examples=200, deadline=None)
@given(
    st.integers(min_value=2, max_value=9).flatmap(
        lambda m: st.tuples(
            st.lists(st.floats(0.0, 1.0), min_size=m, max_size=m),
            st.lists(st.floats(0.0, 2.0), min_size=m, max_size=m),
            st.lists(st.floats(-100.0, 100.0), min_size=m, max_size=m),
            st.lists(st.floats(0.0, 50.0), min_size=m, max_size=m),
        )
    )
)
def test_property_fast_and_km_equal_brute_force(data) -> None:
    lo_raw, spread, w_lo_raw, width = (np.array(v) for v in data)
    f_lower = np.maximum(lo_raw, 0.0)
    f_lower[0] = 1.0  # sum of lower firings >= 1, as the network guarantees
    f_upper = f_lower + spread
    w_lower = w_lo_raw[:, None]
    w_upper = (w_lo_raw + width)[:, None]
    ref_lo, ref_hi = brute_force_interval(f_lower, f_upper, w_lower[:, 0], w_upper[:, 0])
    lower, upper = kernel_interval(f_lower, f_upper, w_lower, w_upper, 1)
    tol = 1e-12 * max(1.0, abs(ref_lo), abs(ref_hi))
    assert abs(lower[0, 0] - ref_lo) <= tol and abs(upper[0, 0] - ref_hi) <= tol
    km_lo, _ = karnik_mendel(f_lower, f_upper, w_lower[:, 0], right=False)
    km_hi, _ = karnik_mendel(f_lower, f_upper, w_upper[:, 0], right=True)
    assert abs(km_lo - ref_lo) <= tol and abs(km_hi - ref_hi) <= tol


def test_switch_sets_reproduce_the_interval() -> None:
    """The deltas of eqs 9-10 from switch_sets give back y_l and y_r exactly."""
    rng = np.random.default_rng(3)
    f_lo, f_hi, w_lo, w_hi = random_system(rng, 8)
    kernel = SwitchKernel.build(w_lo, w_hi)
    firing = np.stack([f_lo, f_hi])[:, :, None]
    high = kernel.switch_sets(firing)[0]  # (E, M)
    lower, upper = kernel.interval(firing)
    for z in range(2):
        g = np.where(high[z], f_hi, f_lo)
        h = np.where(high[2 + z], f_hi, f_lo)
        assert g @ w_lo[:, z] / g.sum() == pytest.approx(lower[z, 0], abs=1e-12)
        assert h @ w_hi[:, z] / h.sum() == pytest.approx(upper[z, 0], abs=1e-12)
        # eq 9: the rules that fire high are those with the smallest lower weights
        assert w_lo[high[z], z].max() <= w_lo[~high[z], z].min(initial=np.inf)


def test_point_firing_gives_the_weighted_average() -> None:
    """With f_lower == f_upper and w_lower == w_upper the interval is the type-1 centroid."""
    rng = np.random.default_rng(5)
    f = rng.random(6) + 0.5
    w = rng.normal(size=(6, 2))
    lower, upper = kernel_interval(f, f, w, w, 1)
    expected = f @ w / f.sum()
    np.testing.assert_allclose(lower[:, 0], expected, rtol=0, atol=1e-13)
    np.testing.assert_allclose(upper[:, 0], expected, rtol=0, atol=1e-13)
