"""Statics of the bridle: where the hook sits in the body frame for given unit positions.

Energy formulation of rig-physics.md: the hook position h minimises
``sum_i k/2 * max(|h - P_i| - l_i, 0)^2 - W * |h - G|``. The max() makes the legs
tension-only, so the leg that goes slack (four legs over-constrain one point) needs no
special case. The solve is vectorised over many unit positions and tabulated once per
payload, so that stepping only interpolates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cable_rig_sim.params import RigParams


class StaticsError(RuntimeError):
    """The statics solve did not converge (a geometry far outside the documented range)."""


@dataclass(frozen=True)
class StaticPose:
    """Static equilibrium for N unit positions (arrays with a leading N axis)."""

    hook_m: np.ndarray  # (N, 3) hook in the body frame
    cog_m: np.ndarray  # (N, 3) centre of gravity of everything the bridle carries
    up: np.ndarray  # (N, 3) world "up" in the body frame, (h - G)/|h - G|
    leg_tension_n: np.ndarray  # (N, 4) legs A, B, C, D; 0 for a slack leg
    tilt_rad: np.ndarray  # (N, 2) [theta_x, theta_y] read at rest


def corners_m(p: RigParams) -> np.ndarray:
    """Leg anchor corners A, B, C, D in the body frame, shape (4, 3)."""
    a, b = p.half_length_m, p.half_width_m
    return np.array([[a, b, 0.0], [-a, b, 0.0], [-a, -b, 0.0], [a, -b, 0.0]])


def diagonals(p: RigParams) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors e1 (C->A, diagonal of unit x) and e2 (D->B, diagonal of unit y)."""
    a, b, d = p.half_length_m, p.half_width_m, p.half_diagonal_m
    return np.array([a, b, 0.0]) / d, np.array([-a, b, 0.0]) / d


def tilt_from_up(p: RigParams, up: np.ndarray) -> np.ndarray:
    """[theta_x, theta_y] in rad from the up vector(s): theta_y about D2 via e1, theta_x via e2."""
    e1, e2 = diagonals(p)
    return np.stack([np.arcsin(up @ e2), np.arcsin(up @ e1)], axis=-1)


def total_mass_kg(p: RigParams) -> float:
    """Mass carried by the bridle: payload, added weights and both sliders."""
    return p.payload_mass_kg + sum(w[0] for w in p.added_weights) + 2.0 * p.slider_mass_kg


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
    return np.einsum("k,nkj->nj", m, r) / m.sum()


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
    n = u.shape[0]
    corners = corners_m(p)
    lengths = p.leg_rest_length_m + np.stack([-u[:, 0], -u[:, 1], u[:, 0], u[:, 1]], axis=1)
    g = combined_cog_m(p, cog, u)
    w = total_mass_kg(p) * p.gravity_m_s2
    k = p.leg_stiffness_n_per_m

    def energy(h: np.ndarray) -> np.ndarray:
        r = np.linalg.norm(h[:, None, :] - corners, axis=2)
        stretch = np.maximum(r - lengths, 0.0)
        return 0.5 * k * np.sum(stretch**2, axis=1) - w * np.linalg.norm(h - g, axis=1)

    h = _initial_guess(p, u)
    eye = np.eye(3)
    for _ in range(60):
        diff = h[:, None, :] - corners  # (N, 4, 3)
        r = np.linalg.norm(diff, axis=2)
        e = diff / r[..., None]
        stretch = np.maximum(r - lengths, 0.0)
        taut = (stretch > 0.0)[..., None, None]
        hg = h - g
        rho = np.linalg.norm(hg, axis=1)
        eg = hg / rho[:, None]
        grad = k * np.einsum("ni,nij->nj", stretch, e) - w * eg
        ratio = (lengths / r)[..., None, None]
        leg_hess = k * ((1.0 - ratio) * eye + ratio * e[..., :, None] * e[..., None, :])
        hess = np.sum(np.where(taut, leg_hess, 0.0), axis=1)
        hess -= (w / rho)[:, None, None] * (eye - eg[:, :, None] * eg[:, None, :])
        # Modified Newton: away from the solution (too few taut legs) the Hessian can be
        # indefinite; flooring its eigenvalues keeps every step a descent direction.
        lam, vec = np.linalg.eigh(hess)
        lam = np.maximum(np.abs(lam), 1e-5 * k)
        step = np.einsum("nij,nj,nkj,nk->ni", vec, 1.0 / lam, vec, grad)
        e0 = energy(h)
        alpha = np.ones(n)
        for _ in range(30):  # backtracking: accept once the energy does not rise
            trial = h - alpha[:, None] * step
            bad = energy(trial) > e0 + 1e-12 * np.abs(e0)
            if not bad.any():
                break
            alpha = np.where(bad, 0.5 * alpha, alpha)
        h = h - alpha[:, None] * step
        if np.max(np.abs(alpha[:, None] * step)) < 1e-13:
            break
    else:
        raise StaticsError(f"statics did not converge for {n} unit positions")
    r = np.linalg.norm(h[:, None, :] - corners, axis=2)
    tension = k * np.maximum(r - lengths, 0.0)
    up = (h - g) / np.linalg.norm(h - g, axis=1)[:, None]
    return StaticPose(hook_m=h, cog_m=g, up=up, leg_tension_n=tension, tilt_rad=tilt_from_up(p, up))


def _initial_guess(p: RigParams, u: np.ndarray) -> np.ndarray:
    """Rigid-leg hook position from the taut-pair relations e_k . h = L0 u_k / d."""
    e1, e2 = diagonals(p)
    d, l0 = p.half_diagonal_m, p.leg_rest_length_m
    basis = np.array([e1[:2], e2[:2]])  # rows: e1, e2 (horizontal parts)
    hxy = np.linalg.solve(basis, (l0 * u / d).T).T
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

    Newton on the two unknowns with a finite-difference Jacobian; each evaluation is a full
    statics solve with units at 0 (the legs' share of the load depends on the CoG).

    Raises:
        StaticsError: no CoG offset gives the tilt, or a statics solve does not converge.
    """
    if p.initial_tilt_deg is None:
        return tuple(float(c) for c in p.cog_offset_m)  # type: ignore[return-value]
    target = np.radians(np.asarray(p.initial_tilt_deg, float))
    gz = p.cog_offset_m[2]
    e1, e2 = diagonals(p)
    rho = p.apex_height_m - gz
    # Linear start: sin(theta_y) = -e1 . G / rho, sin(theta_x) = -e2 . G / rho.
    basis = np.array([e2[:2], e1[:2]])
    gxy = np.linalg.solve(basis, -rho * np.sin(target))
    zero = np.zeros(2)
    for _ in range(20):
        probes = [gxy, gxy + np.array([1e-4, 0.0]), gxy + np.array([0.0, 1e-4])]
        tilts = [solve_statics(p, zero, (c[0], c[1], gz)).tilt_rad[0] for c in probes]
        err = tilts[0] - target
        if np.max(np.abs(err)) < 1e-10:
            break
        jac = np.column_stack([(tilts[1] - tilts[0]) / 1e-4, (tilts[2] - tilts[0]) / 1e-4])
        try:
            gxy = gxy - np.linalg.solve(jac, err)
        except np.linalg.LinAlgError as e:  # the tilt does not respond to the CoG here
            raise StaticsError(
                f"no CoG offset gives initial_tilt_deg={p.initial_tilt_deg} ({e} Jacobian)"
            ) from e
    else:
        raise StaticsError(f"no CoG offset gives initial_tilt_deg={p.initial_tilt_deg}")
    return (float(gxy[0]), float(gxy[1]), float(gz))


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
