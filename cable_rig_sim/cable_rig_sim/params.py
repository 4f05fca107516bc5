"""Parameters of the simulated rig: every number of rig-physics.md, with its unit in its name."""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import cast

import numpy as np

from leveling_common.validation import all_finite, non_negative_finite, positive_finite

# Weight entries are (mass_kg, x_m, y_m, z_m) in the body frame.
Weight = tuple[float, float, float, float]


class StaticsError(RuntimeError):
    """No static equilibrium, or no payload CoG for a requested tilt, was found (either engine)."""


class Keep(enum.Enum):
    """payload_params' default for initial_tilt_deg: "leave it as it is"."""

    KEEP = enum.auto()


KEEP = Keep.KEEP

# Grid points per axis of the statics table at most: 201 x 201 solve in about 2.5 s.
MAX_STATICS_GRID_POINTS = 201


@dataclass(frozen=True)
class RigParams:
    """Geometry, payload, hoist, damping, actuators and integration step of the rig.

    Body frame: origin at the centre of the top surface, x along the long side, z up.
    See docs/rig.md for the meaning and the source of each default.
    """

    # Mechanism geometry (rig-physics.md "Mechanism").
    half_length_m: float = 0.5
    half_width_m: float = 0.3
    leg_rest_length_m: float = 1.0
    leg_stiffness_n_per_m: float = 2e5
    # Payload: its own mass, centre of gravity and radii of gyration about that centre.
    payload_mass_kg: float = 50.0
    cog_offset_m: tuple[float, float, float] = (0.0, 0.0, -0.2)
    added_weights: tuple[Weight, ...] = ()
    initial_tilt_deg: tuple[float, float] | None = None
    # About body x and y through the payload's CoG; 0.34 m puts the rocking mode at 1.8 Hz.
    payload_gyration_radius_m: tuple[float, float] = (0.34, 0.34)
    slider_mass_kg: float = 0.0
    # Hoist rope from the fixed trolley to the hook.
    rope_length_m: float = 2.0
    gravity_m_s2: float = 9.81
    # Modal damping ratios (air drag, rope and joint friction: a few percent).
    sway_damping_ratio: float = 0.02
    rocking_damping_ratio: float = 0.03
    # Linear motion units.
    unit_stroke_m: float = 0.15
    unit_speed_limit_mps: float = 0.01
    unit_accel_limit_mps2: float = 0.1
    # Numerics: the body is integrated exactly (matrix exponential), so the step only
    # samples the actuator profile; 5 ms is 110 steps per rocking period.
    physics_dt_s: float = 0.005
    # Grid of the reference statics table (statics.StaticsTable); stepping tracks the exact
    # equilibrium instead and does not use it.
    statics_grid_step_m: float = 0.005
    # Optional random horizontal force on the payload (gusts), white per physics step.
    wind_force_std_n: float = 0.0

    def __post_init__(self) -> None:
        all_finite(self)
        positive_finite(self, "half_length_m", "half_width_m", "leg_rest_length_m")
        positive_finite(self, "leg_stiffness_n_per_m", "payload_mass_kg", "rope_length_m")
        positive_finite(self, "gravity_m_s2", "unit_stroke_m", "unit_speed_limit_mps")
        positive_finite(self, "unit_accel_limit_mps2", "physics_dt_s", "statics_grid_step_m")
        non_negative_finite(self, "slider_mass_kg", "wind_force_std_n")
        for name in ("sway_damping_ratio", "rocking_damping_ratio"):
            if not 0.0 <= getattr(self, name) < 1.0:
                raise ValueError(f"{name} must be in [0, 1), got {getattr(self, name)}")
        if len(self.cog_offset_m) != 3:
            raise ValueError(f"cog_offset_m must have 3 values (x, y, z), got {self.cog_offset_m}")
        if len(self.payload_gyration_radius_m) != 2 or min(self.payload_gyration_radius_m) <= 0:
            raise ValueError(
                "payload_gyration_radius_m must be 2 positive values (about x, y), "
                f"got {self.payload_gyration_radius_m}"
            )
        for i, w in enumerate(self.added_weights):
            if len(w) != 4 or w[0] <= 0.0:
                raise ValueError(
                    f"added_weights[{i}] must be (mass_kg > 0, x_m, y_m, z_m), got {w}"
                )
        if self.initial_tilt_deg is not None and (
            len(self.initial_tilt_deg) != 2 or max(abs(t) for t in self.initial_tilt_deg) > 20.0
        ):
            raise ValueError(
                f"initial_tilt_deg must be None or 2 angles within +-20 deg, "
                f"got {self.initial_tilt_deg}"
            )
        apex_m = self.apex_height_m
        if not math.isfinite(apex_m) or apex_m < 0.1:
            raise ValueError(
                f"leg_rest_length_m ({self.leg_rest_length_m}) must exceed the half-diagonal "
                f"({self.half_diagonal_m:.3f} m) by enough to put the hook 0.1 m above the table"
            )
        if self.unit_stroke_m >= 0.5 * self.leg_rest_length_m:
            raise ValueError(
                f"unit_stroke_m ({self.unit_stroke_m}) must be below half of leg_rest_length_m"
            )
        if self.cog_offset_m[2] >= apex_m - 0.05:
            raise ValueError(
                f"cog_offset_m z ({self.cog_offset_m[2]}) must lie below the hook "
                f"({apex_m:.3f} m above the table) by at least 0.05 m"
            )
        if self.physics_dt_s > 0.05:
            raise ValueError(f"physics_dt_s must be at most 0.05 s, got {self.physics_dt_s}")
        if self.statics_grid_points > MAX_STATICS_GRID_POINTS:
            raise ValueError(
                f"statics_grid_step_m ({self.statics_grid_step_m}) gives "
                f"{self.statics_grid_points} grid points per axis over the stroke "
                f"+-{self.unit_stroke_m} m; at most {MAX_STATICS_GRID_POINTS} are allowed"
            )

    @property
    def statics_grid_points(self) -> int:
        """Grid points per axis of the statics table over the stroke."""
        return math.ceil(2.0 * self.unit_stroke_m / self.statics_grid_step_m - 1e-9) + 1

    @property
    def half_diagonal_m(self) -> float:
        """Half-diagonal d of the worktable."""
        return math.hypot(self.half_length_m, self.half_width_m)

    @property
    def apex_height_m(self) -> float:
        """Height of the hook above the table with both units at 0 and rigid legs."""
        s = self.leg_rest_length_m**2 - self.half_diagonal_m**2
        return math.sqrt(s) if s > 0 else math.nan


def payload_params(
    p: RigParams,
    resolved_cog_m: Sequence[float],
    *,
    payload_mass_kg: float | None = None,
    cog_offset_m: Sequence[float] | None = None,
    added_weights: Sequence[Sequence[float]] | None = None,
    initial_tilt_deg: Sequence[float] | Keep | None = KEEP,
) -> RigParams:
    """The parameters a run-time payload change of a rig ``p`` switches to (either engine).

    ``resolved_cog_m`` is the payload CoG the rig resolved (from ``initial_tilt_deg`` if it
    was given). Only a new ``initial_tilt_deg`` re-solves the CoG; otherwise the resolved
    one stays put (an added weight tilts the payload) and ``cog_offset_m`` replaces it.

    Raises:
        ValueError: from RigParams validation, naming the field.
    """
    tilt_deg: tuple[float, ...] | None = None
    cog_m: tuple[float, ...] = p.cog_offset_m
    if initial_tilt_deg is KEEP:
        # Freeze the resolved CoG: the payload itself does not move when weights change.
        cog_m = tuple(float(c) for c in resolved_cog_m)
    elif initial_tilt_deg is not None:
        tilt_deg = tuple(float(t) for t in initial_tilt_deg)
    if cog_offset_m is not None:
        cog_m = tuple(float(c) for c in cog_offset_m)
    mass_kg = p.payload_mass_kg if payload_mass_kg is None else float(payload_mass_kg)
    weights: tuple[tuple[float, ...], ...] = p.added_weights
    if added_weights is not None:
        weights = tuple(tuple(float(v) for v in w) for w in added_weights)
    # The casts only state the tuples' lengths, which RigParams checks (naming the field).
    return replace(  # validates
        p,
        initial_tilt_deg=cast("tuple[float, float] | None", tilt_deg),
        cog_offset_m=cast("tuple[float, float, float]", cog_m),
        added_weights=cast("tuple[Weight, ...]", weights),
        payload_mass_kg=mass_kg,
    )


# Geometry and load that both engines take from the parameters (no physics).
def corners_m(p: RigParams) -> np.ndarray:
    """Leg anchor corners A, B, C, D in the body frame, shape (4, 3)."""
    a, b = p.half_length_m, p.half_width_m
    return np.array([[a, b, 0.0], [-a, b, 0.0], [-a, -b, 0.0], [a, -b, 0.0]])


def slider_positions_m(p: RigParams, slider_m: Sequence[float] | np.ndarray) -> np.ndarray:
    """Body-frame slider positions (2, 3): a slider moves opposite to the leg it shortens."""
    pos: np.ndarray = -np.asarray(slider_m, float)[:, None] * np.stack(diagonals(p))
    return pos


def diagonals(p: RigParams) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors e1 (C->A, diagonal of unit x) and e2 (D->B, diagonal of unit y)."""
    a, b, d = p.half_length_m, p.half_width_m, p.half_diagonal_m
    return np.array([a, b, 0.0]) / d, np.array([-a, b, 0.0]) / d


def total_mass_kg(p: RigParams) -> float:
    """Mass carried by the bridle: payload, added weights and both sliders."""
    return p.payload_mass_kg + sum(w[0] for w in p.added_weights) + 2.0 * p.slider_mass_kg
