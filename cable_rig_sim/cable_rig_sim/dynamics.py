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
from dataclasses import dataclass

import numpy as np

from cable_rig_sim.params import RigParams
from cable_rig_sim.statics import point_masses, solve_statics, total_mass_kg

_Q = np.array([[0.0, -1.0], [1.0, 0.0]])


@dataclass(frozen=True)
class BodyModel:
    """Linear model matrices of one payload configuration, linearised with units at 0."""

    mass_kg: float
    inertia_kg_m2: np.ndarray  # (2, 2) about G, axes body x, y
    hook_above_cog_m: float  # l = |h - G|
    mass_matrix: np.ndarray  # (4, 4)
    stiffness: np.ndarray  # (4, 4)
    damping: np.ndarray  # (4, 4)
    mode_frequencies_hz: np.ndarray  # (4,) ascending: sway, sway, rocking, rocking
    mode_shapes: np.ndarray  # (4, 4) mass-normalised columns


def build_body_model(p: RigParams, cog_offset_m: tuple[float, float, float]) -> BodyModel:
    """Mass, stiffness and damping of the hanging load for the given payload CoG."""
    zero = np.zeros(2)
    pose = solve_statics(p, zero, cog_offset_m)
    g_m = pose.cog_m[0]
    length = float(np.linalg.norm(pose.hook_m[0] - g_m))
    m = total_mass_kg(p)
    masses, pos = point_masses(p, cog_offset_m, zero)
    rel = pos[0] - g_m  # (K, 3) about the combined CoG
    rx, ry = p.payload_gyration_radius_m
    inertia = np.diag([p.payload_mass_kg * rx**2, p.payload_mass_kg * ry**2])
    x, y, z = rel[:, 0], rel[:, 1], rel[:, 2]
    # Parallel-axis terms of all point masses (the payload's own CoG included).
    inertia += np.array(
        [
            [np.sum(masses * (y**2 + z**2)), -np.sum(masses * x * y)],
            [-np.sum(masses * x * y), np.sum(masses * (x**2 + z**2))],
        ]
    )
    mass_matrix = np.zeros((4, 4))
    mass_matrix[:2, :2] = m * np.eye(2)
    mass_matrix[2:, 2:] = inertia
    k_rope = m * p.gravity_m_s2 / p.rope_length_m
    k_body = m * p.gravity_m_s2 * length
    stiffness = np.block(
        [
            [k_rope * np.eye(2), -k_rope * length * _Q],
            [-k_rope * length * _Q.T, (k_rope * length**2 + k_body) * np.eye(2)],
        ]
    )
    chol = np.linalg.cholesky(mass_matrix)
    chol_inv = np.linalg.inv(chol)
    lam, vec = np.linalg.eigh(chol_inv @ stiffness @ chol_inv.T)
    omega = np.sqrt(lam)
    shapes = chol_inv.T @ vec  # Phi^T M Phi = I
    zeta = np.array([p.sway_damping_ratio] * 2 + [p.rocking_damping_ratio] * 2)
    damping = mass_matrix @ shapes @ np.diag(2.0 * zeta * omega) @ shapes.T @ mass_matrix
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


@dataclass(frozen=True)
class Discretisation:
    """x[k+1] = phi x[k] + gamma_w w[k] + gamma_dw (w[k+1] - w[k]) + gamma_f f[k]."""

    phi: np.ndarray  # (8, 8)
    gamma_w: np.ndarray  # (8, 2)
    gamma_dw: np.ndarray  # (8, 2)
    gamma_f: np.ndarray  # (8, 2) horizontal force on G, held over the step
    accel: np.ndarray  # (4, 10): q'' = accel @ [x, w] (without the random force)
    accel_f: np.ndarray  # (4, 2)


def discretise(model: BodyModel, dt_s: float) -> Discretisation:
    """Exact discretisation with first-order hold on w and zero-order hold on the force."""
    m_inv = np.linalg.inv(model.mass_matrix)
    a = np.zeros((8, 8))
    a[:4, 4:] = np.eye(4)
    a[4:, :4] = -m_inv @ model.stiffness
    a[4:, 4:] = -m_inv @ model.damping
    b_w = np.zeros((8, 2))
    b_w[4:] = m_inv @ model.stiffness[:, 2:]  # K E w, E selects the rotation rows
    b_f = np.zeros((8, 2))
    b_f[4:] = m_inv[:, :2]
    # Augmented state [x, w, dw/dt*dt, f]: w ramps by dw over the step, f is constant.
    aug = np.zeros((14, 14))
    aug[:8, :8] = a * dt_s
    aug[:8, 8:10] = b_w * dt_s
    aug[8:10, 10:12] = np.eye(2)
    aug[:8, 12:14] = b_f * dt_s
    e = expm(aug)
    return Discretisation(
        phi=e[:8, :8],
        gamma_w=e[:8, 8:10],
        gamma_dw=e[:8, 10:12],
        gamma_f=e[:8, 12:14],
        accel=np.hstack([a[4:], b_w[4:]]),
        accel_f=b_f[4:],
    )


def expm(a: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring with a Taylor series (numpy only).

    The matrices here are small (14 x 14) with a norm well below 1 after scaling, where
    18 Taylor terms are exact to double precision.
    """
    norm = float(np.max(np.sum(np.abs(a), axis=1)))
    squarings = max(0, math.ceil(math.log2(norm / 0.5))) if norm > 0.5 else 0
    scaled = a / (2.0**squarings)
    result = np.eye(a.shape[0])
    term = np.eye(a.shape[0])
    for k in range(1, 19):
        term = term @ scaled / k
        result = result + term
    for _ in range(squarings):
        result = result @ result
    return result
