"""The rig as a MuJoCo model (MJCF), generated from `RigParams`: geometry and masses only.

Nothing here solves anything: MuJoCo computes the leg lengths, forces and motion.

- World frame: the trolley at the origin, z up. The hoist rope is a rigid massless-like link
  on two hinges (a universal joint) at the trolley: inextensible, as in rig-physics.md; the
  hook is a small mass at its end (``HOOK_MASS_SHARE`` of the load, the note's hook has none).
- The table (body frame as in docs/rig.md: origin at the top-surface centre, x along the long
  side, z up) has a free joint and carries the payload's mass and inertia, the added weights
  and the sliders as welded point masses.
- Each half of a bridle cable is a spatial tendon hook -> corner (guide pulley) -> slider, a
  spring with the dead band [0, L0 + d] and stiffness EA/L of one leg: it pulls only when
  stretched. With the slider at -u e1 the table run is d + u, so the free leg is L0 - u, as
  the mechanism sets (rig-physics.md "Mechanism"). The sliders' sites and bodies are moved
  between steps (`model.site_pos`, `model.body_pos`), which is the units' position control.
- A leg's damper acts only while it is taut (`MujocoRig` switches it): MuJoCo's tendon
  damping has no dead band, and a slack cable does not push. The integrator treats it, and
  the joints' damping, implicitly (``implicitfast``).
- The inclinometer mount is the site ``imu`` at the body origin with an accelerometer.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from cable_rig_sim.params import RigParams, corners_m, slider_positions_m, total_mass_kg

# The hook's mass as a share of the load: small enough to change the rocking inertia by
# under 1 %, large enough that its mode on the legs (kHz for a lighter one) can be stepped.
HOOK_MASS_SHARE = 2e-3
# Tiny inertia of a point mass (MuJoCo wants every body's inertia positive).
POINT_INERTIA_KG_M2 = 1e-9
# Structural damping of the legs (wire rope: a few percent), as a ratio of the load bouncing
# on them. The native engine's legs are rigid in the dynamics and need none; here without it
# that bounce (about 16 Hz) would ring for minutes and reach the accelerometer.
LEG_DAMPING_RATIO = 0.02
# Explicit springs are stable for omega * dt < 2; 1 keeps the hook mode well inside.
HOOK_OMEGA_DT = 1.0

CORNERS = ("A", "B", "C", "D")
# Leg k runs through its corner to the slider of its diagonal (A, C: unit x; B, D: unit y).
LEG_SLIDER = {"A": "x", "B": "y", "C": "x", "D": "y"}


def hook_mode_rad_s(p: RigParams) -> float:
    """Upper estimate of the hook's mode on the four legs, from the legs' stiffness alone."""
    return math.sqrt(4.0 * p.leg_stiffness_n_per_m / (HOOK_MASS_SHARE * total_mass_kg(p)))


def leg_damping_n_s_per_m(p: RigParams) -> float:
    """Damper of one taut leg giving the load's vertical bounce LEG_DAMPING_RATIO."""
    cos2 = (p.apex_height_m / p.leg_rest_length_m) ** 2  # legs' share along the vertical
    k_vertical = 4.0 * p.leg_stiffness_n_per_m * cos2
    c_vertical = 2.0 * LEG_DAMPING_RATIO * math.sqrt(k_vertical * total_mass_kg(p))
    return c_vertical / (4.0 * cos2)


def steps_per_substep(p: RigParams, substep_s: float) -> int:
    """MuJoCo steps in one units' step of substep_s: omega_hook * dt <= HOOK_OMEGA_DT."""
    return max(1, math.ceil(substep_s * hook_mode_rad_s(p) / HOOK_OMEGA_DT))


def timestep_s(p: RigParams) -> float:
    """MuJoCo step at the units' longest step ``physics_dt_s``."""
    return p.physics_dt_s / steps_per_substep(p, p.physics_dt_s)


def _v(values: Sequence[float] | np.ndarray) -> str:
    return " ".join(f"{float(v):.12g}" for v in values)


def mjcf(
    p: RigParams, cog_offset_m: Sequence[float], rest_qpos: Sequence[float] | None = None
) -> str:
    """The MJCF of rig ``p`` with the payload's CoG at ``cog_offset_m`` (body frame, m).

    The table starts level with the hook straight below the trolley; `MujocoRig` moves it
    to its static equilibrium, which ``rest_qpos`` (if given) stores as the keyframe "rest".
    """
    m_load = total_mass_kg(p)
    m_hook = HOOK_MASS_SHARE * m_load
    rope = p.rope_length_m
    apex = p.apex_height_m
    rx, ry = p.payload_gyration_radius_m
    m = p.payload_mass_kg
    # Yaw: a thin plate's, the limit A + B = C of a rigid body, a hair inside it so that
    # MuJoCo's check of that inequality survives rounding (the native engine holds yaw).
    inertia = (m * rx**2, m * ry**2, m * (rx**2 + ry**2) * (1.0 - 1e-9))
    sites = ['<site name="imu" pos="0 0 0" size="0.02" rgba="0.9 0.6 0.1 1"/>']
    for name, pos in zip(CORNERS, corners_m(p), strict=True):
        sites.append(f'<site name="corner_{name}" pos="{_v(pos)}" size="0.012"/>')
    for axis, pos in zip("xy", slider_positions_m(p, [0.0, 0.0]), strict=True):
        sites.append(
            f'<site name="slider_{axis}" pos="{_v(pos)}" size="0.015" rgba="0.2 0.4 0.9 1"/>'
        )
    children = []
    for i, (mass, x, y, z) in enumerate(p.added_weights):
        children.append(
            f'<body name="weight_{i}" pos="{_v((x, y, z))}"><inertial pos="0 0 0" mass="{mass:.12g}"'
            f' diaginertia="{_v([POINT_INERTIA_KG_M2] * 3)}"/>'
            f'<geom type="sphere" size="0.03" rgba="0.3 0.3 0.3 1"/></body>'
        )
    if p.slider_mass_kg > 0.0:
        for axis, pos in zip("xy", slider_positions_m(p, [0.0, 0.0]), strict=True):
            children.append(
                f'<body name="slider_mass_{axis}" pos="{_v(pos)}"><inertial pos="0 0 0" '
                f'mass="{p.slider_mass_kg:.12g}" diaginertia="{_v([POINT_INERTIA_KG_M2] * 3)}"/>'
                "</body>"
            )
    tendons = []
    for name in CORNERS:
        tendons.append(
            f'<spatial name="leg_{name}" stiffness="{p.leg_stiffness_n_per_m:.12g}" '
            f'springlength="0 {p.leg_rest_length_m + p.half_diagonal_m:.12g}" width="0.004">'
            f'<site site="hook"/><site site="corner_{name}"/>'
            f'<site site="slider_{LEG_SLIDER[name]}"/></spatial>'
        )
    table_z = -rope - apex
    keyframe = (
        ""
        if rest_qpos is None
        else f'\n  <keyframe><key name="rest" qpos="{_v(rest_qpos)}"/></keyframe>'
    )
    nl = "\n      "
    return f"""<mujoco model="cable_rig">
  <!-- Generated by cable_rig_sim.mujoco_model from RigParams; open it with `python -m
       mujoco.viewer -\\-mjcf=FILE`. Payload CoG {_v(cog_offset_m)} m (body frame). -->
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{timestep_s(p):.12g}" gravity="0 0 {-p.gravity_m_s2:.12g}" integrator="implicitfast">
    <flag contact="disable"/>
  </option>
  <visual><global offwidth="960" offheight="720"/></visual>
  <default><geom contype="0" conaffinity="0"/></default>
  <worldbody>
    <light pos="0 0 1" dir="0 0 -1" directional="true"/>
    <camera name="overview" pos="2.6 -2.6 {table_z + 0.9:.6g}" xyaxes="1 1 0 -0.25 0.25 1"/>
    <geom name="trolley" type="box" size="0.3 0.08 0.05" pos="0 0 0.05" rgba="0.5 0.5 0.5 1"/>
    <body name="rope" pos="0 0 0">
      <joint name="rope_x" type="hinge" axis="1 0 0"/>
      <joint name="rope_y" type="hinge" axis="0 1 0"/>
      <inertial pos="0 0 {-rope:.12g}" mass="{m_hook:.12g}" diaginertia="{_v([m_hook * 1e-4] * 3)}"/>
      <geom type="capsule" fromto="0 0 0 0 0 {-rope:.12g}" size="0.006" rgba="0.2 0.2 0.2 1"/>
      <site name="hook" pos="0 0 {-rope:.12g}" size="0.02" rgba="0.8 0.1 0.1 1"/>
    </body>
    <body name="table" pos="0 0 {table_z:.12g}">
      <freejoint name="table"/>
      <inertial pos="{_v(cog_offset_m)}" mass="{m:.12g}" diaginertia="{_v(inertia)}"/>
      <geom name="worktable" type="box" size="{p.half_length_m:.12g} {p.half_width_m:.12g} 0.01"
            pos="0 0 -0.01" rgba="0.75 0.7 0.6 1"/>
      <geom name="payload" type="box" size="{0.6 * p.half_length_m:.6g} {0.6 * p.half_width_m:.6g} {max(0.02, -0.5 * cog_offset_m[2]):.6g}"
            pos="0 0 {min(-0.02, cog_offset_m[2]):.6g}" rgba="0.4 0.5 0.6 0.8"/>
      {nl.join(sites)}
      {nl.join(children)}
    </body>
  </worldbody>
  <tendon>
    {(nl[:-2]).join(tendons)}
  </tendon>
  <sensor><accelerometer name="inclinometer" site="imu"/></sensor>{keyframe}
</mujoco>
"""
