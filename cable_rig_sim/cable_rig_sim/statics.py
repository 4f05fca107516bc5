"""Statics of the bridle: where the hook sits in the body frame for given unit positions.

Energy formulation of rig-physics.md: the hook position h minimises
``sum_i k/2 * max(|h - P_i| - l_i, 0)^2 - W * |h - G|``. The max() makes the legs
tension-only, so the leg that goes slack (four legs over-constrain one point) needs no
special case. The solve is vectorised over many unit positions; the stepping loop tracks
the equilibrium by Newton continuation (`track_row`). The energy's derivatives and the
tracking are compiled kernels (numba), one row at a time.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields, replace

import numpy as np
from numba import njit

from cable_rig_sim.params import RigParams, StaticsError, corners_m, diagonals, total_mass_kg


@dataclass(frozen=True)
class StaticPose:
    """Static equilibrium for N unit positions (arrays with a leading N axis)."""

    hook_m: np.ndarray  # (N, 3) hook in the body frame
    cog_m: np.ndarray  # (N, 3) centre of gravity of everything the bridle carries
    up: np.ndarray  # (N, 3) world "up" in the body frame, (h - G)/|h - G|
    leg_tension_n: np.ndarray  # (N, 4) legs A, B, C, D; 0 for a slack leg
    tilt_rad: np.ndarray  # (N, 2) [theta_x, theta_y] read at rest


def tilt_from_up(p: RigParams, up: np.ndarray) -> np.ndarray:
    """[theta_x, theta_y] in rad from the up vector(s): theta_y about D2 via e1, theta_x via e2."""
    e1, e2 = diagonals(p)
    return np.stack([np.arcsin(up @ e2), np.arcsin(up @ e1)], axis=-1)


def point_masses(
    p: RigParams, cog_offset_m: tuple[float, float, float], unit_pos_m: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Masses (K,) and body-frame positions (N, K, 3) of payload, weights and sliders.

    A slider moves opposite to the shortened leg: unit x at +u shortens leg A, so the
    cable (and the slider clamped to it) moves towards C, i.e. the slider sits at -u * e1.
    """
    u = np.atleast_2d(unit_pos_m)
    e1, e2 = diagonals(p)
    n = u.shape[0]
    masses = [p.payload_mass_kg] + [w[0] for w in p.added_weights]
    pos = [np.broadcast_to(np.asarray(cog_offset_m, float), (n, 3))]
    pos += [np.broadcast_to(np.asarray(w[1:], float), (n, 3)) for w in p.added_weights]
    if p.slider_mass_kg > 0.0:
        masses += [p.slider_mass_kg, p.slider_mass_kg]
        pos += [-u[:, :1] * e1, -u[:, 1:2] * e2]
    return np.asarray(masses), np.stack(pos, axis=1)


def combined_cog_m(
    p: RigParams, cog_offset_m: tuple[float, float, float], unit_pos_m: np.ndarray
) -> np.ndarray:
    """Centre of gravity (N, 3) of everything the bridle carries."""
    m, r = point_masses(p, cog_offset_m, unit_pos_m)
    cog: np.ndarray = np.einsum("k,nkj->nj", m, r) / m.sum()
    return cog


@dataclass(frozen=True)
class Bridle:
    """What the statics of N rigs need, one row each: geometry, legs, load and its CoG.

    Rows may differ in anything (payload, weights, geometry), so many payloads solve as
    one vectorised problem instead of one table per payload.
    """

    corners_m: np.ndarray  # (N, 4, 3) leg anchors A, B, C, D
    e1: np.ndarray  # (N, 3) diagonal of unit x
    e2: np.ndarray  # (N, 3) diagonal of unit y
    rest_length_m: np.ndarray  # (N,) L0
    stiffness_n_per_m: np.ndarray  # (N,) k
    weight_n: np.ndarray  # (N,) W
    cog_at_zero_m: np.ndarray  # (N, 3) combined CoG with both units at 0
    slider_share: np.ndarray  # (N,) slider mass / total mass: G moves by -share * u_k e_k

    @classmethod
    def of(cls, params: Sequence[RigParams], cog_offsets_m: np.ndarray) -> Bridle:
        """Rows for each RigParams with its payload CoG (N, 3)."""
        zero = np.zeros(2)
        rows = [
            (
                corners_m(p),
                *diagonals(p),
                p.leg_rest_length_m,
                p.leg_stiffness_n_per_m,
                total_mass_kg(p) * p.gravity_m_s2,
                combined_cog_m(p, tuple(c), zero)[0],
                p.slider_mass_kg / total_mass_kg(p),
            )
            for p, c in zip(params, np.asarray(cog_offsets_m, float), strict=True)
        ]
        return cls(*(np.array(col, dtype=float) for col in zip(*rows, strict=True)))

    def take(self, rows: np.ndarray) -> Bridle:
        """The bridles of the given rows (an index array)."""
        return Bridle(*(getattr(self, f.name)[rows] for f in fields(self)))

    def lengths_m(self, u: np.ndarray) -> np.ndarray:
        """Unstretched leg lengths (N, 4): l_A = L0 - u_x, l_B = L0 - u_y, l_C, l_D = L0 + u."""
        lengths = np.empty((len(u), 4))
        _lengths(self.rest_length_m, np.ascontiguousarray(u, dtype=float), lengths)
        return lengths

    def tensions_n(self, h: np.ndarray, lengths: np.ndarray) -> np.ndarray:
        """Leg tensions (N, 4) with the hook at h (N, 3) and unstretched legs ``lengths``."""
        r = np.linalg.norm(h[:, None, :] - self.corners_m, axis=2)
        tension: np.ndarray = self.stiffness_n_per_m[:, None] * np.maximum(r - lengths, 0.0)
        return tension

    def cog_m(self, u: np.ndarray) -> np.ndarray:
        """Combined CoG (N, 3) at unit positions u (N, 2): the sliders sit at -u_k e_k."""
        cog = np.empty((len(u), 3))
        u = np.ascontiguousarray(u, dtype=float)
        _cogs(self.cog_at_zero_m, self.slider_share, self.e1, self.e2, u, cog)
        return cog


def _gradient_hessian(
    b: Bridle, h: np.ndarray, lengths: np.ndarray, g: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Gradient (N, 3) and Hessian (N, 3, 3) of the energy in the hook position h, and
    which legs (N, 4) are taut there."""
    n = len(h)
    grad, hess, taut = np.empty((n, 3)), np.empty((n, 3, 3)), np.empty((n, 4), dtype=np.bool_)
    _gradients_hessians(
        b.corners_m, b.stiffness_n_per_m, b.weight_n, lengths, g, h, grad, hess, taut
    )
    return grad, hess, taut


# The kernels below are compiled (numba, cached on disk): the tracking runs twice per
# physics step on every moving rig, and as numpy array operations its per-call overhead
# was half of a closed-loop episode's time. Each row is computed on its own, in the same
# order of operations whatever the batch, so a row's numbers never depend on the others.
# error_model="numpy": a division by zero gives inf/NaN as in numpy, not an exception.

# A row that crossed a kink iterates until its active set holds and its step is below
# KINK_TOL_M (then it is converged to ~1e-18 m), at most KINK_ITERATIONS times.
KINK_ITERATIONS = 6
KINK_TOL_M = 1e-9
# A row counts as settled once its Newton step is below this (its error is then ~1e-20 m).
SETTLED_STEP_M = 1e-12


@njit(cache=True, error_model="numpy")
def lengths_row(rest_length: float, slider: np.ndarray, out: np.ndarray) -> None:
    """Unstretched leg lengths (4,) of one row at slider positions (2,)."""
    out[0], out[1] = rest_length - slider[0], rest_length - slider[1]
    out[2], out[3] = rest_length + slider[0], rest_length + slider[1]


@njit(cache=True, error_model="numpy")
def cog_row(
    cog0: np.ndarray,
    share: float,
    e1: np.ndarray,
    e2: np.ndarray,
    slider: np.ndarray,
    out: np.ndarray,
) -> None:
    """Combined CoG (3,) of one row at slider positions (2,): the sliders sit at -s_k e_k."""
    for j in range(3):
        out[j] = cog0[j] - share * (slider[0] * e1[j] + slider[1] * e2[j])


@njit(cache=True, error_model="numpy")
def _lengths(rest_length: np.ndarray, u: np.ndarray, out: np.ndarray) -> None:
    for n in range(u.shape[0]):
        lengths_row(rest_length[n], u[n], out[n])


@njit(cache=True, error_model="numpy")
def _cogs(
    cog0: np.ndarray,
    share: np.ndarray,
    e1: np.ndarray,
    e2: np.ndarray,
    u: np.ndarray,
    out: np.ndarray,
) -> None:
    for n in range(u.shape[0]):
        cog_row(cog0[n], share[n], e1[n], e2[n], u[n], out[n])


@njit(cache=True, error_model="numpy")
def _row_gradient_hessian(
    c: np.ndarray,
    k: float,
    w: float,
    lengths: np.ndarray,
    g: np.ndarray,
    h: np.ndarray,
    grad: np.ndarray,
    hess: np.ndarray,
    taut: np.ndarray,
) -> None:
    """One row of `_gradient_hessian`: corners c (4, 3), stiffness k, weight w, leg lengths
    (4,), CoG g (3,) and hook h (3,) in; grad (3,), hess (3, 3) and taut (4,) written."""
    # Tension-only: a slack leg (stretch 0) adds nothing; a taut one pulls with k * stretch
    # along e = d / r and has the Hessian k ((1 - l/r) I + l/r e e^T).
    g0 = g1 = g2 = 0.0
    h00 = h01 = h02 = h11 = h12 = h22 = 0.0
    iso = 0.0
    for i in range(4):
        d0, d1, d2 = h[0] - c[i, 0], h[1] - c[i, 1], h[2] - c[i, 2]
        r = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        stretch = max(r - lengths[i], 0.0)
        taut[i] = stretch > 0.0
        ratio = lengths[i] / r if taut[i] else 0.0
        pull_leg, curvature = k * stretch / r, k * ratio / (r * r)
        g0, g1, g2 = g0 + pull_leg * d0, g1 + pull_leg * d1, g2 + pull_leg * d2
        h00, h01, h02 = (
            h00 + curvature * d0 * d0,
            h01 + curvature * d0 * d1,
            h02 + curvature * d0 * d2,
        )
        h11, h12, h22 = (
            h11 + curvature * d1 * d1,
            h12 + curvature * d1 * d2,
            h22 + curvature * d2 * d2,
        )
        iso += k * ((1.0 if taut[i] else 0.0) - ratio)
    # The load: -W |h - G|, pulling the hook away from the CoG.
    q0, q1, q2 = h[0] - g[0], h[1] - g[1], h[2] - g[2]
    rho2 = q0 * q0 + q1 * q1 + q2 * q2
    pull = w / math.sqrt(rho2)
    grad[0], grad[1], grad[2] = g0 - pull * q0, g1 - pull * q1, g2 - pull * q2
    iso -= pull
    p = pull / rho2
    hess[0, 0] = h00 + iso + p * q0 * q0
    hess[1, 1] = h11 + iso + p * q1 * q1
    hess[2, 2] = h22 + iso + p * q2 * q2
    hess[0, 1] = hess[1, 0] = h01 + p * q0 * q1
    hess[0, 2] = hess[2, 0] = h02 + p * q0 * q2
    hess[1, 2] = hess[2, 1] = h12 + p * q1 * q2


@njit(cache=True, error_model="numpy")
def _gradients_hessians(
    corners: np.ndarray,
    k: np.ndarray,
    w: np.ndarray,
    lengths: np.ndarray,
    g: np.ndarray,
    h: np.ndarray,
    grad: np.ndarray,
    hess: np.ndarray,
    taut: np.ndarray,
) -> None:
    """`_row_gradient_hessian` for every row (N leading each array)."""
    for n in range(h.shape[0]):
        _row_gradient_hessian(
            corners[n], k[n], w[n], lengths[n], g[n], h[n], grad[n], hess[n], taut[n]
        )


@njit(cache=True, error_model="numpy")
def _solve_symmetric3(a: np.ndarray, v: np.ndarray, out: np.ndarray) -> None:
    """out = a^-1 v for one symmetric 3 x 3 a, by the adjugate (Newton's Hessians are
    positive definite where it is used)."""
    co_a = a[1, 1] * a[2, 2] - a[1, 2] * a[1, 2]
    co_b = a[0, 2] * a[1, 2] - a[0, 1] * a[2, 2]
    co_c = a[0, 1] * a[1, 2] - a[0, 2] * a[1, 1]
    co_d = a[0, 0] * a[2, 2] - a[0, 2] * a[0, 2]
    co_e = a[0, 1] * a[0, 2] - a[0, 0] * a[1, 2]
    co_f = a[0, 0] * a[1, 1] - a[0, 1] * a[0, 1]
    inv_det = 1.0 / (a[0, 0] * co_a + a[0, 1] * co_b + a[0, 2] * co_c)
    out[0] = (co_a * v[0] + co_b * v[1] + co_c * v[2]) * inv_det
    out[1] = (co_b * v[0] + co_d * v[1] + co_e * v[2]) * inv_det
    out[2] = (co_c * v[0] + co_e * v[1] + co_f * v[2]) * inv_det


@njit(cache=True, error_model="numpy")
def _row_taut(c: np.ndarray, lengths: np.ndarray, h: np.ndarray, taut: np.ndarray) -> None:
    """Which legs (4,) are taut at hook h (3,), as `_row_gradient_hessian` decides."""
    for i in range(4):
        d0, d1, d2 = h[0] - c[i, 0], h[1] - c[i, 1], h[2] - c[i, 2]
        taut[i] = max(math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) - lengths[i], 0.0) > 0.0


@njit(cache=True, error_model="numpy")
def track_row(
    c: np.ndarray,
    k: float,
    w: float,
    lengths: np.ndarray,
    g: np.ndarray,
    hook: np.ndarray,
    scratch: np.ndarray,
) -> bool:
    """One step of the rest pose's tracking for one row: moves ``hook`` (3,) in place.

    The incremental solve of the stepping loop (Newton continuation along the units' path):
    a unit moves at most a few hundredths of a mm per physics step, so one Newton iteration
    from the previous equilibrium lands within about 1e-9 m of the new one, and the
    iterations of the following steps remove what is left. Where the step makes a leg
    change between taut and slack (a kink of the energy, where the local quadratic model
    does not hold and plain Newton can cycle), the row iterates on until its active set
    holds and the step is small. Returns True if it still switched after KINK_ITERATIONS:
    then the caller finishes the row with the damped solver. ``scratch``: (5, 4) floats.
    """
    grad, step = scratch[0, :3], scratch[1, :3]
    hess = scratch[2:5, :3]
    taut, after = np.empty(4, dtype=np.bool_), np.empty(4, dtype=np.bool_)
    for it in range(KINK_ITERATIONS + 1):
        _row_gradient_hessian(c, k, w, lengths, g, hook, grad, hess, taut)
        _solve_symmetric3(hess, grad, step)
        hook -= step
        _row_taut(c, lengths, hook, after)
        kink = False
        for i in range(4):
            kink |= taut[i] != after[i]
        if it > 0:  # a row at a kink iterates until its step is small too
            kink |= max(abs(step[0]), abs(step[1]), abs(step[2])) > KINK_TOL_M
        if not kink:
            return False
    return True


@njit(cache=True, error_model="numpy")
def rotation_vector_one(up0: float, up1: float, up2: float) -> tuple[float, float]:
    """Yaw-free rotation vector (r_x, r_y) of the body->world rotation that maps the unit
    vector ``up`` to z."""
    nh = math.hypot(up0, up1)
    scale = math.atan2(nh, up2) / nh if nh > 1e-15 else 1.0
    return up1 * scale, -up0 * scale


@njit(cache=True, error_model="numpy")
def _rotation_vectors(up: np.ndarray, out: np.ndarray) -> None:
    for n in range(up.shape[0]):
        out[n, 0], out[n, 1] = rotation_vector_one(up[n, 0], up[n, 1], up[n, 2])


def solve_statics(
    p: RigParams, unit_pos_m: np.ndarray, cog_offset_m: tuple[float, float, float] | None = None
) -> StaticPose:
    """Solve the equilibrium for unit positions of shape (2,) or (N, 2), by damped Newton.

    Args:
        p: rig parameters.
        unit_pos_m: [u_x, u_y] in m, one row per configuration.
        cog_offset_m: payload CoG to use instead of ``p.cog_offset_m`` (initial-tilt solve).

    Raises:
        StaticsError: when Newton does not converge.
    """
    cog = p.cog_offset_m if cog_offset_m is None else cog_offset_m
    u = np.atleast_2d(np.asarray(unit_pos_m, float))
    one = Bridle.of([p], np.asarray([cog], float))
    return solve_bridle(one.take(np.zeros(len(u), dtype=int)), u)


def solve_bridle(b: Bridle, u: np.ndarray, h0: np.ndarray | None = None) -> StaticPose:
    """Equilibrium of row i of ``b`` at unit positions u[i] (N, 2), from any start.

    Modified Newton with a backtracking line search: away from the solution (too few taut
    legs) the Hessian can be indefinite, and flooring its eigenvalues keeps every step a
    descent direction. ``h0`` (N, 3) starts it elsewhere than the rigid-leg hook.

    Raises:
        StaticsError: when Newton does not converge.
    """
    n = u.shape[0]
    lengths = b.lengths_m(u)
    g = b.cog_m(u)
    w, k = b.weight_n, b.stiffness_n_per_m

    def energy(h: np.ndarray) -> np.ndarray:
        r = np.linalg.norm(h[:, None, :] - b.corners_m, axis=2)
        stretch = np.maximum(r - lengths, 0.0)
        e: np.ndarray = 0.5 * k * np.sum(stretch**2, axis=1) - w * np.linalg.norm(h - g, axis=1)
        return e

    h = _initial_guess(b, u) if h0 is None else np.array(h0, float)
    active = np.ones(n, dtype=bool)  # a row stops on its own step, so rows do not interact
    for _ in range(60):
        grad, hess, _ = _gradient_hessian(b, h, lengths, g)
        lam, vec = np.linalg.eigh(hess)
        lam = np.maximum(np.abs(lam), 1e-5 * k[:, None])
        step = np.einsum("nij,nj,nkj,nk->ni", vec, 1.0 / lam, vec, grad)
        e0 = energy(h)
        alpha = np.ones(n)
        for _ in range(30):  # backtracking: accept once the energy does not rise
            trial = h - alpha[:, None] * step
            bad = energy(trial) > e0 + 1e-12 * np.abs(e0)
            if not bad.any():
                break
            alpha = np.where(bad, 0.5 * alpha, alpha)
        moved = alpha[:, None] * step
        h = h - np.where(active[:, None], moved, 0.0)
        active &= np.max(np.abs(moved), axis=1) >= 1e-13
        if not active.any():
            break
    else:
        raise StaticsError(f"statics did not converge for {n} unit positions")
    return _pose(b, h, lengths, g)


def _pose(b: Bridle, h: np.ndarray, lengths: np.ndarray, g: np.ndarray) -> StaticPose:
    tension = b.tensions_n(h, lengths)
    up = (h - g) / np.linalg.norm(h - g, axis=1)[:, None]
    tilt = np.stack(
        [np.arcsin(np.sum(up * b.e2, axis=1)), np.arcsin(np.sum(up * b.e1, axis=1))], axis=-1
    )
    return StaticPose(hook_m=h, cog_m=g, up=up, leg_tension_n=tension, tilt_rad=tilt)


def _initial_guess(b: Bridle, u: np.ndarray) -> np.ndarray:
    """Rigid-leg hook position from the taut-pair relations e_k . h = L0 u_k / d."""
    d = np.linalg.norm(b.corners_m[:, 0, :2], axis=1)
    l0 = b.rest_length_m
    basis = np.stack([b.e1[:, :2], b.e2[:, :2]], axis=1)  # rows: e1, e2 (horizontal parts)
    hxy = np.linalg.solve(basis, ((l0 / d)[:, None] * u)[..., None])[..., 0]
    hz = np.sqrt(np.maximum(l0**2 - d**2 - np.sum(hxy**2, axis=1), 0.01))
    return np.column_stack([hxy, hz + 1e-3])


def rotation_vector_from_up(up: np.ndarray) -> np.ndarray:
    """Yaw-free rotation vector(s) (N, 2) of the body->world rotation that maps ``up`` to z."""
    up = np.ascontiguousarray(up, dtype=float)
    out = np.empty((len(up), 2))
    _rotation_vectors(up, out)
    return out


def resolve_cog_offset(p: RigParams) -> tuple[float, float, float]:
    """Payload CoG in the body frame; with ``initial_tilt_deg`` the x, y that give that tilt.

    Raises:
        StaticsError: no CoG offset gives the tilt, or a statics solve does not converge.
    """
    # The ignore: a tuple of a (3,) row's floats has 3, which mypy cannot count.
    return tuple(float(c) for c in resolve_cog_offsets([p])[0])  # type: ignore[return-value]


def resolve_cog_offsets(params: Sequence[RigParams]) -> np.ndarray:
    """Payload CoGs (N, 3) of many rigs at once (see :func:`resolve_cog_offset`).

    Newton on the two unknowns x, y with a finite-difference Jacobian; each evaluation is a
    full statics solve with units at 0 (the legs' share of the load depends on the CoG).
    All rows and their two probes solve as one vectorised problem; a row stops once its
    own tilt error is below 1e-10 rad.

    Raises:
        StaticsError: no CoG offset gives the tilt, or a statics solve does not converge.
    """
    cogs = np.array([p.cog_offset_m for p in params], dtype=float).reshape(-1, 3)
    todo = np.array([p.initial_tilt_deg is not None for p in params], dtype=bool)
    if not todo.any():
        return cogs
    rows = np.flatnonzero(todo)
    sub = [params[i] for i in rows.tolist()]
    target = np.radians(np.array([p.initial_tilt_deg for p in sub], float))
    gz = cogs[rows, 2]
    bridle = Bridle.of(sub, cogs[rows])
    e1, e2 = bridle.e1, bridle.e2
    rho = np.array([p.apex_height_m for p in sub]) - gz
    # Linear start: sin(theta_y) = -e1 . G / rho, sin(theta_x) = -e2 . G / rho.
    basis = np.stack([e2[:, :2], e1[:, :2]], axis=1)
    gxy = np.linalg.solve(basis, (-rho[:, None] * np.sin(target))[..., None])[..., 0]
    active = np.arange(len(sub))
    probe = np.array([[0.0, 0.0], [1e-4, 0.0], [0.0, 1e-4]])
    for _ in range(20):
        n = len(active)
        cand = (gxy[active][:, None, :] + probe).reshape(-1, 2)  # (3n, 2)
        b = bridle.take(np.repeat(active, 3))
        shift = np.column_stack([cand, np.repeat(gz[active], 3)]) - cogs[rows][np.repeat(active, 3)]
        b = replace(b, cog_at_zero_m=b.cog_at_zero_m + shift * _payload_share(sub, active))
        tilts = solve_bridle(b, np.zeros((3 * n, 2))).tilt_rad.reshape(n, 3, 2)
        err = tilts[:, 0] - target[active]
        done = np.max(np.abs(err), axis=1) < 1e-10
        jac = np.stack([tilts[:, 1] - tilts[:, 0], tilts[:, 2] - tilts[:, 0]], axis=2) / 1e-4
        solvable = np.abs(np.linalg.det(jac)) > 1e-300
        if not np.all(solvable | done):
            bad = sub[active[~(solvable | done)][0]]
            raise StaticsError(
                f"no CoG offset gives initial_tilt_deg={bad.initial_tilt_deg} (singular Jacobian)"
            )
        go = ~done
        if go.any():
            delta = np.linalg.solve(jac[go], err[go][..., None])[..., 0]
            gxy[active[go]] -= delta
        active = active[go]
        if not len(active):
            break
    else:
        raise StaticsError(
            f"no CoG offset gives initial_tilt_deg={sub[active[0]].initial_tilt_deg}"
        )
    cogs[rows, :2] = gxy
    return cogs


def _payload_share(params: Sequence[RigParams], rows: np.ndarray) -> np.ndarray:
    """Payload mass / total mass (3n, 1): how far the combined CoG moves with the payload's."""
    share = np.array([params[i].payload_mass_kg / total_mass_kg(params[i]) for i in rows])
    return np.repeat(share, 3)[:, None]


class StaticsTable:
    """Equilibrium body rotation tabulated on a grid of unit positions, bilinear lookup.

    Only the yaw-free rotation vector [r_x, r_y] of the rest pose is stored: the dynamics
    need the pose the body settles to, everything else follows from the rotation.
    """

    def __init__(self, p: RigParams, cog_offset_m: tuple[float, float, float]) -> None:
        n = p.statics_grid_points
        self.grid_m = np.linspace(-p.unit_stroke_m, p.unit_stroke_m, n)
        ux, uy = np.meshgrid(self.grid_m, self.grid_m, indexing="ij")
        pose = solve_statics(p, np.column_stack([ux.ravel(), uy.ravel()]), cog_offset_m)
        rot = rotation_vector_from_up(pose.up).reshape(n, n, 2)
        self._origin = float(self.grid_m[0])
        self._inv_step = (n - 1) / (2.0 * p.unit_stroke_m)
        self._last = n - 2
        # Python lists: scalar lookups in the stepping loop are cheaper than numpy indexing.
        self._rx: list[list[float]] = rot[..., 0].tolist()
        self._ry: list[list[float]] = rot[..., 1].tolist()

    def rotation(self, ux: float, uy: float) -> tuple[float, float]:
        """Rest rotation vector [r_x, r_y] (rad) at unit positions (ux, uy) in m."""
        fx = (ux - self._origin) * self._inv_step
        fy = (uy - self._origin) * self._inv_step
        i = min(max(int(fx), 0), self._last)
        j = min(max(int(fy), 0), self._last)
        tx, ty = fx - i, fy - j
        w00, w10, w01, w11 = (1 - tx) * (1 - ty), tx * (1 - ty), (1 - tx) * ty, tx * ty
        rx, ry = self._rx, self._ry
        return (
            w00 * rx[i][j] + w10 * rx[i + 1][j] + w01 * rx[i][j + 1] + w11 * rx[i + 1][j + 1],
            w00 * ry[i][j] + w10 * ry[i + 1][j] + w01 * ry[i][j + 1] + w11 * ry[i + 1][j + 1],
        )
