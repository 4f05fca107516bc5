"""Statics of the bridle: where the hook sits in the body frame for given unit positions.

Energy formulation of rig-physics.md: the hook position h minimises
``sum_i k/2 * max(|h - P_i| - l_i, 0)^2 - W * |h - G|``. The max() makes the legs
tension-only, so the leg that goes slack (four legs over-constrain one point) needs no
special case. The solve is vectorised over many unit positions and tabulated once per
payload, so that stepping only interpolates.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields, replace

import numpy as np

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
        lengths: np.ndarray = self.rest_length_m[:, None] + u @ _LEG_SIGNS
        return lengths

    def tensions_n(self, h: np.ndarray, lengths: np.ndarray) -> np.ndarray:
        """Leg tensions (N, 4) with the hook at h (N, 3) and unstretched legs ``lengths``."""
        r = np.linalg.norm(h[:, None, :] - self.corners_m, axis=2)
        tension: np.ndarray = self.stiffness_n_per_m[:, None] * np.maximum(r - lengths, 0.0)
        return tension

    def cog_m(self, u: np.ndarray) -> np.ndarray:
        """Combined CoG (N, 3) at unit positions u (N, 2): the sliders sit at -u_k e_k."""
        if not self.slider_share.any():  # massless sliders: G does not move
            return self.cog_at_zero_m
        shift = u[:, :1] * self.e1 + u[:, 1:2] * self.e2
        cog: np.ndarray = self.cog_at_zero_m - self.slider_share[:, None] * shift
        return cog


def _gradient_hessian(
    b: Bridle, h: np.ndarray, lengths: np.ndarray, g: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Gradient (N, 3) and Hessian (N, 3, 3) of the energy in the hook position h, and
    which legs (N, 4) are taut there."""
    k = b.stiffness_n_per_m[:, None]
    diff = h[:, None, :] - b.corners_m  # (N, 4, 3)
    r = np.sqrt(np.einsum("nij,nij->ni", diff, diff))
    stretch = np.maximum(r - lengths, 0.0)
    # Tension-only: a slack leg (stretch 0) adds nothing; a taut one pulls with k * stretch
    # along e = diff / r and has the Hessian k ((1 - l/r) I + l/r e e^T).
    taut = stretch > 0.0
    ratio = np.where(taut, lengths / r, 0.0)
    hg = h - g
    rho2 = np.einsum("ni,ni->n", hg, hg)
    pull = b.weight_n / np.sqrt(rho2)  # W / rho
    grad = np.einsum("ni,nij->nj", k * stretch / r, diff) - pull[:, None] * hg
    scaled = diff * (k * ratio / (r * r))[..., None]
    hess = np.swapaxes(scaled, 1, 2) @ diff
    iso = np.sum(k * (taut - ratio), axis=1) - pull
    hess[:, _DIAG, _DIAG] += iso[:, None]
    hess += (pull / rho2)[:, None, None] * (hg[:, :, None] * hg[:, None, :])
    return grad, hess, taut


_DIAG = np.arange(3)
_LEG_SIGNS = np.array([[-1.0, 0.0, 1.0, 0.0], [0.0, -1.0, 0.0, 1.0]])  # u -> leg changes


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


def track_bridle(
    b: Bridle, u: np.ndarray, h: np.ndarray, rows: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """One Newton iteration from hook positions h (N, 3) towards the equilibrium at u (N, 2).

    The incremental solve of the stepping loop (Newton continuation along the units' path):
    a unit moves at most a few hundredths of a mm per physics step, so one iteration from
    the previous equilibrium lands within about 1e-9 m of the new one, and the iterations
    of the following steps remove what is left. Where the step would make a leg change
    between taut and slack (a kink of the energy, where the local quadratic model does not
    hold and plain Newton can cycle), that row is solved to convergence by the damped
    solver instead. Only ``rows`` (an index array; None: all) are updated, each on its own
    data alone. Returns the new h and each row's Newton step length in m (0 elsewhere).
    """
    if rows is None:
        sub, hs, us = b, h, u
    else:
        sub, hs, us = b.take(rows), h[rows], u[rows]
    lengths, g = sub.lengths_m(us), sub.cog_m(us)
    step, taut = _newton_step(sub, hs, lengths, g)
    new = hs - step
    # Across a kink (a leg turns taut or slack) the local quadratic model changes: iterate
    # such rows on until their active set holds, and where plain Newton keeps switching
    # (it can cycle between the two sides) let the damped solver finish the row.
    switched = taut != _taut(sub, new, lengths)
    kink = np.flatnonzero(np.any(switched, axis=1)) if switched.any() else _NO_ROWS
    for _ in range(KINK_ITERATIONS):
        if not len(kink):
            break
        at, old = sub.take(kink), new[kink]
        step, taut = _newton_step(at, old, lengths[kink], g[kink])
        new[kink] = old - step
        switched = np.any(taut != _taut(at, new[kink], lengths[kink]), axis=1)
        kink = kink[switched | (np.max(np.abs(step), axis=1) > KINK_TOL_M)]
    if len(kink):
        new[kink] = solve_bridle(sub.take(kink), us[kink]).hook_m
    size = np.max(np.abs(new - hs), axis=1)
    if rows is None:
        return new, size
    h, step_m = h.copy(), np.zeros(len(h))
    h[rows], step_m[rows] = new, size
    return h, step_m


def _newton_step(
    b: Bridle, h: np.ndarray, lengths: np.ndarray, g: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The Newton step (N, 3) at h, and which legs (N, 4) are taut there."""
    grad, hess, taut = _gradient_hessian(b, h, lengths, g)
    if len(h) < _ADJUGATE_FROM_ROWS:  # LAPACK's per-call cost is lower for a few rows
        return np.linalg.solve(hess, grad[..., None])[..., 0], taut
    return solve_symmetric3(hess, grad), taut


# Both solves are exact to rounding; the adjugate's elementwise operations win from here on.
_ADJUGATE_FROM_ROWS = 32


def solve_symmetric3(m: np.ndarray, v: np.ndarray) -> np.ndarray:
    """x with m x = v for symmetric 3 x 3 matrices m (N, 3, 3), by the adjugate.

    Elementwise over N (several times faster than a LAPACK call per matrix for the
    batches here); Newton uses it on positive definite Hessians.
    """
    a, b, c = m[:, 0, 0], m[:, 0, 1], m[:, 0, 2]
    d, e, f = m[:, 1, 1], m[:, 1, 2], m[:, 2, 2]
    co_a, co_b, co_c = d * f - e * e, c * e - b * f, b * e - c * d
    co_d, co_e, co_f = a * f - c * c, b * c - a * e, a * d - b * b
    inv_det = 1.0 / (a * co_a + b * co_b + c * co_c)
    v0, v1, v2 = v[:, 0], v[:, 1], v[:, 2]
    out = np.empty_like(v)
    out[:, 0] = (co_a * v0 + co_b * v1 + co_c * v2) * inv_det
    out[:, 1] = (co_b * v0 + co_d * v1 + co_e * v2) * inv_det
    out[:, 2] = (co_c * v0 + co_e * v1 + co_f * v2) * inv_det
    return out


def _taut(b: Bridle, h: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Which legs (N, 4) are stretched at hook positions h (as _gradient_hessian decides)."""
    diff = h[:, None, :] - b.corners_m
    taut: np.ndarray = np.sqrt(np.einsum("nij,nij->ni", diff, diff)) - lengths > 0.0
    return taut


# A row that crossed a kink iterates until its active set holds and its step is below
# KINK_TOL_M (then it is converged to ~1e-18 m), at most KINK_ITERATIONS times.
KINK_ITERATIONS = 6
KINK_TOL_M = 1e-9
_NO_ROWS = np.empty(0, dtype=np.intp)  # no row crossed a kink (shared, never written)
_NO_ROWS.flags.writeable = False
# A row counts as settled once its Newton step is below this (its error is then ~1e-20 m).
SETTLED_STEP_M = 1e-12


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
    nh = np.hypot(up[:, 0], up[:, 1])
    angle = np.arctan2(nh, up[:, 2])
    scale = np.where(nh > 1e-15, angle / np.where(nh > 1e-15, nh, 1.0), 1.0)
    return np.column_stack([up[:, 1] * scale, -up[:, 0] * scale])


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
