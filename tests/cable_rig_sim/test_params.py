"""RigParams validation: a bad value is a ValueError that names the field."""

from __future__ import annotations

import pytest

from cable_rig_sim.params import RigParams


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("payload_mass_kg", 0.0),
        ("leg_stiffness_n_per_m", -1.0),
        ("unit_speed_limit_mps", float("nan")),
        ("cog_offset_m", (0.0, 0.0)),
        ("cog_offset_m", (0.0, 0.0, 0.9)),
        ("added_weights", ((1.0, 0.0, 0.0),)),
        ("added_weights", ((-1.0, 0.0, 0.0, 0.0),)),
        ("initial_tilt_deg", (30.0, 0.0)),
        ("sway_damping_ratio", 1.0),
        ("physics_dt_s", 0.1),
        ("unit_stroke_m", 0.6),
        ("leg_rest_length_m", 0.55),
        ("payload_gyration_radius_m", (0.3, 0.0)),
    ],
)
def test_invalid_value_names_the_field(field: str, value: object) -> None:
    with pytest.raises(ValueError, match=field):
        RigParams(**{field: value})


def test_defaults_are_the_physics_note() -> None:
    p = RigParams()
    assert p.half_diagonal_m == pytest.approx(0.583, abs=1e-3)
    assert p.apex_height_m == pytest.approx(0.8124, abs=1e-4)
