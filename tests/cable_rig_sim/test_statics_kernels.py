"""The compiled statics kernels against a plain numpy reference written here: the energy's
gradient and Hessian, and the tracking step (`track_row`) with its kink handling."""

from __future__ import annotations

import numpy as np

from cable_rig_sim.params import RigParams
from cable_rig_sim.statics import (
    KINK_ITERATIONS,
    KINK_TOL_M,
    Bridle,
    _gradient_hessian,
    solve_bridle,
    track_row,
)
from tests.cable_rig_sim.test_batch import payloads


def reference_gradient_hessian(
    b: Bridle, h: np.ndarray, lengths: np.ndarray, g: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """E(h) = sum_i k/2 max(|h - P_i| - l_i, 0)^2 - W |h - G|: its gradient and Hessian,
    term by term, one row at a time."""
    n = len(h)
    grad, hess, taut = np.zeros((n, 3)), np.zeros((n, 3, 3)), np.zeros((n, 4), dtype=bool)
    for row in range(n):
        k, w = b.stiffness_n_per_m[row], b.weight_n[row]
        for i in range(4):
            d = h[row] - b.corners_m[row, i]
            r = float(np.linalg.norm(d))
            stretch = r - lengths[row, i]
            if stretch <= 0.0:
                continue  # slack: no force, no stiffness
            taut[row, i] = True
            e = d / r
            grad[row] += k * stretch * e
            hess[row] += k * (
                (1.0 - lengths[row, i] / r) * np.eye(3) + lengths[row, i] / r * np.outer(e, e)
            )
        q = h[row] - g[row]
        rho = float(np.linalg.norm(q))
        grad[row] -= w * q / rho
        hess[row] -= w / rho * (np.eye(3) - np.outer(q, q) / rho**2)
    return grad, hess, taut


def reference_track(b: Bridle, u: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The tracking rule, row by row with the reference derivatives and numpy's solve."""
    lengths, g = b.lengths_m(u), b.cog_m(u)
    new = h.copy()
    for row in range(len(h)):
        one = b.take(np.array([row]))
        hook = h[row : row + 1].copy()
        for it in range(KINK_ITERATIONS + 1):
            grad, hess, taut = reference_gradient_hessian(
                one, hook, lengths[row : row + 1], g[row : row + 1]
            )
            step = np.linalg.solve(hess[0], grad[0])
            hook = hook - step
            _, _, after = reference_gradient_hessian(
                one, hook, lengths[row : row + 1], g[row : row + 1]
            )
            kink = bool((after != taut).any())
            if it > 0:
                kink |= bool(np.abs(step).max() > KINK_TOL_M)
            if not kink:
                break
        else:
            hook = solve_bridle(one, u[row : row + 1]).hook_m
        new[row] = hook[0]
    return new, np.abs(new - h).max(axis=1)


def track(b: Bridle, u: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """`track_row` on every row, finished by the damped solve where it says so (as the
    rig's substep does)."""
    lengths, g = b.lengths_m(u), b.cog_m(u)
    new, scratch = h.copy(), np.empty((5, 4))
    for row in range(len(h)):
        args = (b.corners_m[row], b.stiffness_n_per_m[row], b.weight_n[row], lengths[row], g[row])
        if track_row(*args, new[row], scratch):
            new[row] = solve_bridle(b.take(np.array([row])), u[row : row + 1]).hook_m[0]
    return new, np.abs(new - h).max(axis=1)


def bridles(n: int) -> tuple[Bridle, np.ndarray]:
    params = payloads(n, seed=5)
    return Bridle.of(params, np.array([p.cog_offset_m for p in params])), np.random.default_rng(
        3
    ).uniform(-0.14, 0.14, (n, 2))


def test_gradient_and_hessian_equal_the_term_by_term_reference() -> None:
    b, u = bridles(40)
    lengths, g = b.lengths_m(u), b.cog_m(u)
    rest = solve_bridle(b, u).hook_m
    # At rest, near it, and far off (legs slack on one side, or all taut).
    hooks = [rest, rest + 1e-4, rest + np.random.default_rng(4).normal(0.0, 0.02, rest.shape)]
    kinds = set()
    for h in hooks:
        grad, hess, taut = _gradient_hessian(b, h, lengths, g)
        want = reference_gradient_hessian(b, h, lengths, g)
        np.testing.assert_array_equal(taut, want[2])
        kinds |= {int(t) for t in taut.sum(axis=1)}
        scale = np.abs(want[1]).max(axis=(1, 2))
        np.testing.assert_allclose(grad, want[0], rtol=0, atol=1e-10 * scale.max())
        np.testing.assert_allclose(hess, want[1], rtol=1e-12, atol=1e-12 * scale.max())
        np.testing.assert_array_equal(hess, np.swapaxes(hess, 1, 2))  # symmetric
    assert len(kinds) > 1  # the points covered more than one active set


def test_tracking_equals_the_reference_including_kinks() -> None:
    """Units moved from each row's equilibrium, by small and by large moves: the kernel's
    tracking lands where the reference rule lands, and some rows crossed a kink."""
    b, u = bridles(30)
    h = solve_bridle(b, u).hook_m
    rng = np.random.default_rng(6)
    crossed = 0
    for move_m in (1e-5, 1e-3, 2e-2):
        u2 = np.clip(u + rng.normal(0.0, move_m, u.shape), -0.15, 0.15)
        got, size = track(b, u2, h)
        want, want_size = reference_track(b, u2, h)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
        np.testing.assert_allclose(size, want_size, rtol=0, atol=1e-12)
        lengths = b.lengths_m(u2)
        before = _gradient_hessian(b, h, lengths, b.cog_m(u2))[2]
        after = _gradient_hessian(b, got, lengths, b.cog_m(u2))[2]
        crossed += int((before != after).any(axis=1).sum())
    assert crossed > 0


def test_a_default_rig_tracks_to_the_solved_equilibrium() -> None:
    b = Bridle.of([RigParams()], np.array([[0.0, 0.0, -0.2]]))
    u = np.array([[0.03, -0.05]])
    h = solve_bridle(b, np.zeros((1, 2))).hook_m
    for _ in range(20):  # a few iterations from far off
        h, _ = track(b, u, h)
    np.testing.assert_allclose(h, solve_bridle(b, u).hook_m, rtol=0, atol=1e-12)
