"""ROS parameters of the rig node: the node's own settings and one per RigParams field.

``RigNodeConfig`` carries the node's settings with their specs in the field metadata;
RigParams belongs to the pure physics, so its specs are the table ``RIG_SPECS`` here. Both
are declared by ``leveling_common.params.declare``.

Representations that ROS parameters cannot hold directly:

- ``added_weights``: flat double array ``[m1, x1, y1, z1, m2, x2, ...]`` (kg, m, m, m per
  weight, body frame); empty array for none.
- ``initial_tilt_deg``: ``[theta_x, theta_y]`` in deg, or an empty array for "not used".
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from cable_rig_sim.engines import ENGINES, unknown_engine
from cable_rig_sim.params import RigParams
from leveling_common.interface import JOINT_NAMES
from leveling_common.params import Param, Type, param
from leveling_common.validation import distinct_names, positive_finite

# Fields that change the payload: applied while running (CableRig.set_payload).
PAYLOAD_FIELDS = ("payload_mass_kg", "cog_offset_m", "added_weights", "initial_tilt_deg")
_AT_RESET = " (takes effect at rig/reset)"


@dataclass(frozen=True)
class RigNodeConfig:
    """The node's own settings (the physics is RigParams)."""

    imu_rate_hz: float = field(
        default=100.0,
        metadata=param(
            "rate of rig/imu and of the physics steps, Hz (simulated time)",
            (1.0, 2000.0),
            read_only=True,
        ),
    )
    real_time_factor: float = field(
        default=1.0,
        metadata=param("simulated seconds per wall second of the wall timer", (0.01, 1000.0)),
    )
    publish_clock: bool = field(
        default=False,
        metadata=param("publish simulated time on /clock and stamp messages with it", None, True),
    )
    wall_timer: bool = field(
        default=True,
        metadata=param("step on a wall timer; false: the owner calls advance(dt_s)", None, True),
    )
    seed: int = field(
        default=0,
        metadata=param("random seed of the rig (gusts)" + _AT_RESET, (0, 2**31 - 1)),
    )
    frame_id: str = field(default="payload", metadata=param("frame of rig/imu"))
    scene_rate_hz: float = field(
        default=10.0,
        metadata=param(
            "rate of rig/scene and rig/transform, Hz (simulated time; 0: not published)",
            (0.0, 100.0),
            read_only=True,
        ),
    )
    diagnostics_period_s: float = field(
        default=1.0,
        metadata=param("period of /diagnostics reports, simulated s", (0.01, 60.0)),
    )
    joint_names: tuple[str, ...] = field(
        default=JOINT_NAMES,
        metadata=param("names of the two units in rig/joint_states: [x, y]", None, True),
    )
    unit_backlash_mm: float = field(
        default=0.0,
        metadata=param("lead-screw play of each unit, mm (0: none)" + _AT_RESET, (0.0, 10.0)),
    )
    command_owner_timeout_s: float = field(
        default=1.0,
        metadata=param(
            "rig/position_commands belong to one publisher until it is silent this long, "
            "simulated s (an empty command releases them at once)",
            (0.01, 60.0),
        ),
    )

    engine: str = field(
        default="native",
        metadata=param(
            "physics: native (linearised dynamics about the exact statics) or mujoco "
            "(MuJoCo's rigid body, elastic legs and rope)",
            None,
            True,
        ),
    )

    def __post_init__(self) -> None:
        if self.engine not in ENGINES:
            raise unknown_engine(self.engine)
        positive_finite(self, "imu_rate_hz", "real_time_factor", "diagnostics_period_s")
        positive_finite(self, "command_owner_timeout_s")
        distinct_names(self, "joint_names", 2)


def _spec(description: str, bounds: tuple[float, float] | None = None, **kw: Any) -> Param:
    return Param(description, bounds, **kw)


RIG_SPECS = {
    "half_length_m": _spec("half of the worktable's long side (body x), m", (0.01, 5.0)),
    "half_width_m": _spec("half of the worktable's short side (body y), m", (0.01, 5.0)),
    "leg_rest_length_m": _spec(
        "unstretched length L0 of each bridle leg with the units at 0, m", (0.1, 10.0)
    ),
    "leg_stiffness_n_per_m": _spec("axial stiffness of one leg (tension only), N/m", (1e3, 1e9)),
    "payload_mass_kg": _spec("payload mass, kg (unknown to the controller)", (0.1, 10000.0)),
    "cog_offset_m": _spec("[x, y, z] payload centre of gravity in the body frame, m"),
    "added_weights": _spec(
        "flat [m, x, y, z, ...] point weights, kg and m in the body frame",
        type=Type.DOUBLE_ARRAY,
    ),
    "initial_tilt_deg": _spec(
        "[theta_x, theta_y] rest tilt with units at 0 (sets CoG x, y); [] = off",
        type=Type.DOUBLE_ARRAY,
    ),
    "payload_gyration_radius_m": _spec("[r_x, r_y] payload radii of gyration about its CoG, m"),
    "slider_mass_kg": _spec("mass of each slider (moves with its unit), kg"),
    "rope_length_m": _spec("hoist rope length from the trolley to the hook, m"),
    "gravity_m_s2": _spec("gravitational acceleration, m/s^2"),
    "sway_damping_ratio": _spec("damping ratio of the two sway modes", (0.0, 0.99)),
    "rocking_damping_ratio": _spec("damping ratio of the two rocking modes", (0.0, 0.99)),
    "unit_stroke_m": _spec("stroke of each linear unit, +- m", (0.001, 0.49)),
    "unit_speed_limit_mps": _spec("speed limit of each linear unit, m/s", (1e-5, 1.0)),
    "unit_accel_limit_mps2": _spec("acceleration limit of each linear unit, m/s^2", (1e-4, 100.0)),
    "physics_dt_s": _spec("longest physics substep, s", (1e-5, 0.05)),
    "statics_grid_step_m": _spec("grid step of the statics table, m", (1e-4, 0.05)),
    "wind_force_std_n": _spec(
        "std of a random horizontal force on the payload per physics step, N"
    ),
}
for _name, _s in RIG_SPECS.items():
    if _name not in PAYLOAD_FIELDS:
        RIG_SPECS[_name] = dataclasses.replace(_s, description=_s.description + _AT_RESET)
RIG_NAMES = frozenset(RIG_SPECS)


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
