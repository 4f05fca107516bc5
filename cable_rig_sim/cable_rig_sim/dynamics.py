"""Small-motion dynamics of the load hanging on the hoist rope (sway and rocking).

Coordinates q = [s_x, s_y, r_x, r_y]: s is the horizontal world position of the centre of
gravity G (trolley point above the origin), r the yaw-free rotation vector of the body
(body -> world). The sliders enter only through the rest rotation w = r_eq(u) from the
statics table. With the hook massless on a rope of length L and the hook l above G:

    x_G - x_hook = l * Q (r - w),  Q = [[0, -1], [1, 0]]
    T = m/2 |s'|^2 + 1/2 r'^T J r'
    V = m g/(2L) |s - l Q (r - w)|^2 + m g l/2 |r - w|^2

so M q'' + C q' + K q = K E w with a diagonal mass matrix. This is the linearisation of the
rigid body on a string about its current rest pose: 2 sway modes (whole load about the
trolley) and 2 rocking modes (payload about the hook). Yaw has no gravity stiffness and is
not excited at first order; it is held at zero. C is built from modal damping ratios.
The system is integrated exactly (matrix exponential) with the input w linear over a step.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np

from cable_rig_sim.params import RigParams, total_mass_kg
from cable_rig_sim.statics import Bridle, point_masses, solve_bridle

_Q = np.array([[0.0, -1.0], [1.0, 0.0]])


@dataclass(frozen=True)
class BodyModel:
    """Linear model matrices of N payload configurations (leading N axis), units at 0."""

    mass_kg: np.ndarray  # (N,)
    inertia_kg_m2: np.ndarray  # (N, 2, 2) about G, axes body x, y
    hook_above_cog_m: np.ndarray  # (N,) l = |h - G|
    mass_matrix: np.ndarray  # (N, 4, 4)
    stiffness: np.ndarray  # (N, 4, 4)
    damping: np.ndarray  # (N, 4, 4)
    mode_frequencies_hz: np.ndarray  # (N, 4) ascending: sway, sway, rocking, rocking
    mode_shapes: np.ndarray  # (N, 4, 4) mass-normalised columns

    def row(self, i: int) -> BodyModel:
        """The model of row i alone, without the leading axis."""
        return BodyModel(*(getattr(self, f.name)[i] for f in fields(self)))


def build_body_models(
    params: Sequence[RigParams], cog_offsets_m: np.ndarray, bridle: Bridle
) -> BodyModel:
    """Mass, stiffness and damping of N hanging loads: params[i] with payload CoG row i.

    ``bridle`` is ``Bridle.of(params, cog_offsets_m)`` (passed in: the caller has it).
    """
    n = len(params)
    pose = solve_bridle(bridle, np.zeros((n, 2)))
    g_m = pose.cog_m
    length = np.linalg.norm(pose.hook_m - g_m, axis=1)
    m = np.array([total_mass_kg(p) for p in params])
    grav = np.array([p.gravity_m_s2 for p in params])
    rope = np.array([p.rope_length_m for p in params])
    inertia = np.zeros((n, 2, 2))
    for i, p in enumerate(params):
        cog = tuple(float(c) for c in cog_offsets_m[i])
        # The ignore: a tuple of a (3,) row's floats has 3, which mypy cannot count.
        masses, pos = point_masses(p, cog, np.zeros(2))  # type: ignore[arg-type]
        x, y, z = (pos[0] - g_m[i]).T  # about the combined CoG
        rx, ry = p.payload_gyration_radius_m
        # Own radii of gyration plus the parallel-axis terms of all point masses.
        inertia[i] = np.diag([p.payload_mass_kg * rx**2, p.payload_mass_kg * ry**2]) + np.array(
            [
                [np.sum(masses * (y**2 + z**2)), -np.sum(masses * x * y)],
                [-np.sum(masses * x * y), np.sum(masses * (x**2 + z**2))],
            ]
        )
    mass_matrix = np.zeros((n, 4, 4))
    mass_matrix[:, :2, :2] = m[:, None, None] * np.eye(2)
    mass_matrix[:, 2:, 2:] = inertia
    k_rope = (m * grav / rope)[:, None, None]
    k_body = (m * grav * length)[:, None, None]
    ell = length[:, None, None]
    stiffness = np.zeros((n, 4, 4))
    stiffness[:, :2, :2] = k_rope * np.eye(2)
    stiffness[:, :2, 2:] = -k_rope * ell * _Q
    stiffness[:, 2:, :2] = -k_rope * ell * _Q.T
    stiffness[:, 2:, 2:] = (k_rope * ell**2 + k_body) * np.eye(2)
    chol_inv = np.linalg.inv(np.linalg.cholesky(mass_matrix))
    chol_inv_t = np.swapaxes(chol_inv, 1, 2)
    lam, vec = np.linalg.eigh(chol_inv @ stiffness @ chol_inv_t)
    omega = np.sqrt(lam)
    shapes = chol_inv_t @ vec  # Phi^T M Phi = I
    zeta = np.array([[p.sway_damping_ratio] * 2 + [p.rocking_damping_ratio] * 2 for p in params])
    modal = (2.0 * zeta * omega)[:, :, None] * np.eye(4)
    damping = mass_matrix @ shapes @ modal @ np.swapaxes(shapes, 1, 2) @ mass_matrix
    return BodyModel(
        mass_kg=m,
        inertia_kg_m2=inertia,
        hook_above_cog_m=length,
        mass_matrix=mass_matrix,
        stiffness=stiffness,
        damping=damping,
        mode_frequencies_hz=omega / (2.0 * math.pi),
        mode_shapes=shapes,
    )


def build_body_model(p: RigParams, cog_offset_m: tuple[float, float, float]) -> BodyModel:
    """The model of one payload configuration (no leading axis)."""
    cogs = np.asarray([cog_offset_m], float)
    return build_body_models([p], cogs, Bridle.of([p], cogs)).row(0)


@dataclass(frozen=True)
class Discretisation:
    """x[k+1] = phi x[k] + gamma_w w[k] + gamma_dw (w[k+1] - w[k]) + gamma_f f[k], per row."""

    phi: np.ndarray  # (N, 8, 8)
    gamma_w: np.ndarray  # (N, 8, 2)
    gamma_dw: np.ndarray  # (N, 8, 2)
    gamma_f: np.ndarray  # (N, 8, 2) horizontal force on G, held over the step
    accel: np.ndarray  # (N, 4, 10): q'' = accel @ [x, w] (without the random force)
    accel_f: np.ndarray  # (N, 4, 2)


def continuous(model: BodyModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x' = a x + b_w w + b_f f for x = [q, q'] (N, 8): a (N, 8, 8), b_w, b_f (N, 8, 2)."""
    n = model.mass_matrix.shape[0]
    m_inv = np.linalg.inv(model.mass_matrix)
    a = np.zeros((n, 8, 8))
    a[:, :4, 4:] = np.eye(4)
    a[:, 4:, :4] = -m_inv @ model.stiffness
    a[:, 4:, 4:] = -m_inv @ model.damping
    b_w = np.zeros((n, 8, 2))
    b_w[:, 4:] = m_inv @ model.stiffness[:, :, 2:]  # K E w, E selects the rotation rows
    b_f = np.zeros((n, 8, 2))
    b_f[:, 4:] = m_inv[:, :, :2]
    return a, b_w, b_f


def discretise(model: BodyModel, dt_s: float) -> Discretisation:
    """Exact discretisation with first-order hold on w and zero-order hold on the force."""
    a, b_w, b_f = continuous(model)
    n = a.shape[0]
    # Augmented state [x, w, dw/dt*dt, f]: w ramps by dw over the step, f is constant.
    aug = np.zeros((n, 14, 14))
    aug[:, :8, :8] = a * dt_s
    aug[:, :8, 8:10] = b_w * dt_s
    aug[:, 8:10, 10:12] = np.eye(2)
    aug[:, :8, 12:14] = b_f * dt_s
    e = expm(aug)
    return Discretisation(
        phi=e[:, :8, :8],
        gamma_w=e[:, :8, 8:10],
        gamma_dw=e[:, :8, 10:12],
        gamma_f=e[:, :8, 12:14],
        accel=np.concatenate([a[:, 4:], b_w[:, 4:]], axis=2),
        accel_f=b_f[:, 4:],
    )


def expm(a: np.ndarray) -> np.ndarray:
    """Matrix exponential of a stack (N, n, n) by scaling and squaring with a Taylor series.

    The matrices here are small (14 x 14) with a norm well below 1 after scaling, where
    18 Taylor terms are exact to double precision. Each matrix gets its own number of
    squarings, so a row's result does not depend on the others in the stack.
    """
    norm = np.max(np.sum(np.abs(a), axis=2), axis=1)
    squarings = np.where(norm > 0.5, np.ceil(np.log2(np.maximum(norm, 0.5) / 0.5)), 0.0).astype(int)
    scaled = a / (2.0**squarings)[:, None, None]
    eye = np.broadcast_to(np.eye(a.shape[1]), a.shape)
    result = eye.copy()
    term = eye.copy()
    for k in range(1, 19):
        term = term @ scaled / k
        result = result + term
    for s in range(int(squarings.max(initial=0))):
        more = squarings > s
        result[more] = result[more] @ result[more]
    return result
