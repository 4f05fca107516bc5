"""ROS parameters of the rig node: one per RigParams field, with descriptors and conversion.

Representations that ROS parameters cannot hold directly:

- ``added_weights``: flat double array ``[m1, x1, y1, z1, m2, x2, ...]`` (kg, m, m, m per
  weight, body frame); empty array for none.
- ``initial_tilt_deg``: ``[theta_x, theta_y]`` in deg, or an empty array for "not used".
"""

from __future__ import annotations

import dataclasses
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, ParameterType

from cable_rig_sim.params import RigParams

# Fields that change the payload: applied at once through CableRig.set_payload.
PAYLOAD_FIELDS = ("payload_mass_kg", "cog_offset_m", "added_weights", "initial_tilt_deg")

_DESCRIPTIONS = {
    "half_length_m": "half of the worktable's long side (body x), m",
    "half_width_m": "half of the worktable's short side (body y), m",
    "leg_rest_length_m": "unstretched length L0 of each bridle leg with the units at 0, m",
    "leg_stiffness_n_per_m": "axial stiffness of one leg (tension only), N/m",
    "payload_mass_kg": "payload mass, kg (unknown to the controller)",
    "cog_offset_m": "[x, y, z] payload centre of gravity in the body frame, m",
    "added_weights": "flat [m, x, y, z, ...] point weights, kg and m in the body frame",
    "initial_tilt_deg": "[theta_x, theta_y] rest tilt with units at 0 (sets CoG x, y); [] = off",
    "payload_gyration_radius_m": "[r_x, r_y] payload radii of gyration about its CoG, m",
    "slider_mass_kg": "mass of each slider (moves with its unit), kg",
    "rope_length_m": "hoist rope length from the trolley to the hook, m",
    "gravity_m_s2": "gravitational acceleration, m/s^2",
    "sway_damping_ratio": "damping ratio of the two sway modes",
    "rocking_damping_ratio": "damping ratio of the two rocking modes",
    "unit_stroke_m": "stroke of each linear unit, +- m",
    "unit_speed_limit_mps": "speed limit of each linear unit, m/s",
    "unit_accel_limit_mps2": "acceleration limit of each linear unit, m/s^2",
    "physics_dt_s": "longest physics substep, s",
    "statics_grid_step_m": "grid step of the statics table, m",
    "wind_force_std_n": "std of a random horizontal force on the payload per physics step, N",
}

_RANGES = {
    "half_length_m": (0.01, 5.0),
    "half_width_m": (0.01, 5.0),
    "leg_rest_length_m": (0.1, 10.0),
    "leg_stiffness_n_per_m": (1e3, 1e9),
    "payload_mass_kg": (0.1, 10000.0),
    "sway_damping_ratio": (0.0, 0.99),
    "rocking_damping_ratio": (0.0, 0.99),
    "unit_stroke_m": (0.001, 0.49),
    "unit_speed_limit_mps": (1e-5, 1.0),
    "unit_accel_limit_mps2": (1e-4, 100.0),
    "physics_dt_s": (1e-5, 0.05),
    "statics_grid_step_m": (1e-4, 0.05),
}


def declarations() -> list[tuple[str, Any, ParameterDescriptor]]:
    """(name, default, descriptor) for every RigParams field."""
    defaults = RigParams()
    out = []
    for f in dataclasses.fields(RigParams):
        value = getattr(defaults, f.name)
        note = "" if f.name in PAYLOAD_FIELDS else " (takes effect at /rig/reset)"
        desc = ParameterDescriptor(description=_DESCRIPTIONS[f.name] + note)
        if f.name in ("added_weights", "initial_tilt_deg"):
            default: Any = []
            desc.dynamic_typing = True  # an empty array has no element type in ROS
        elif isinstance(value, tuple):
            default = [float(v) for v in value]
            desc.type = ParameterType.PARAMETER_DOUBLE_ARRAY
        else:
            default = float(value)
            desc.type = ParameterType.PARAMETER_DOUBLE
            if f.name in _RANGES:
                lo, hi = _RANGES[f.name]
                desc.floating_point_range = [FloatingPointRange(from_value=lo, to_value=hi)]
        out.append((f.name, default, desc))
    return out


def to_rig_params(values: dict[str, Any]) -> RigParams:
    """Build RigParams from ROS parameter values.

    Raises:
        ValueError: a value of the wrong shape, or one RigParams rejects (names the field).
    """
    kwargs: dict[str, Any] = {}
    for f in dataclasses.fields(RigParams):
        try:
            kwargs[f.name] = _convert(f.name, values[f.name])
        except (TypeError, ValueError) as e:
            if f.name in str(e):
                raise
            raise ValueError(f"{f.name}: {e}") from e
    return RigParams(**kwargs)


def _convert(name: str, v: Any) -> Any:
    if name == "added_weights":
        flat = [float(x) for x in (v or [])]
        if len(flat) % 4:
            raise ValueError(
                "added_weights must be a flat array [m, x, y, z, ...] (a multiple of 4 "
                f"values), got {len(flat)} values"
            )
        return tuple(tuple(flat[i : i + 4]) for i in range(0, len(flat), 4))
    if name == "initial_tilt_deg":
        tilt = [float(x) for x in (v or [])]
        if len(tilt) not in (0, 2):
            raise ValueError(f"initial_tilt_deg must be [] or [theta_x, theta_y], got {tilt}")
        return tuple(tilt) if tilt else None
    if isinstance(v, int | float):
        return float(v)
    return tuple(float(x) for x in v)  # rclpy hands double arrays over as array.array
