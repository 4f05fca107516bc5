"""The rig node refuses values it cannot build, and a failed /rig/reset keeps it running."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

import cable_rig_sim.node as rig_node
from cable_rig_sim import ros_params
from cable_rig_sim.node import CableRigSimNode
from cable_rig_sim.params import StaticsError
from cable_rig_sim.physics import CableRig
from tests.ros_harness import Nodes, params

TILT_DEG = [2.0, -1.0]


class Rig(Nodes):
    """The rig node (stepped by hand) and a probe node with a /rig/reset client."""

    def __init__(self, context: Any) -> None:
        super().__init__(context)
        overrides = params({"wall_timer": False, "initial_tilt_deg": TILT_DEG})
        self.node = self.add(CableRigSimNode(context=context, parameter_overrides=overrides))
        self.client = self.probe.create_client(Trigger, "/rig/reset")
        self.spin_until(self.client.service_is_ready)

    def set(self, name: str, value: Any) -> Any:
        return self.node.set_parameters([Parameter(name, value=value)])[0]

    def reset(self) -> Trigger.Response:
        return self.call(self.client, Trigger.Request())

    def reset_rig(self) -> CableRig:
        """The rig a /rig/reset builds from the current parameters."""
        return CableRig(ros_params.to_rig_params(self.node._values()))


@pytest.fixture
def rig(ros_context: Any) -> Iterator[Rig]:
    r = Rig(ros_context)
    try:
        yield r
    finally:
        r.close()


def test_values_the_rig_cannot_be_built_from_are_refused_with_a_reason(rig: Rig) -> None:
    for name, value in (
        ("leg_stiffness_n_per_m", 1e-6),
        ("leg_rest_length_m", 100.0),
        ("statics_grid_step_m", 1e-5),
        ("half_length_m", 1e-6),
        ("half_width_m", 10.0),
    ):
        result = rig.set(name, value)
        assert not result.successful and name in result.reason, (name, result.reason)
    result = rig.set("statics_grid_step_m", 0.001)  # in range, but a 301 x 301 table
    assert not result.successful and "grid points" in result.reason
    # Each value in range, but together the statics do not converge: refused, not deferred
    # to a /rig/reset that would fail.
    assert rig.set("leg_rest_length_m", 10.0).successful
    result = rig.set("half_length_m", 0.01)
    assert not result.successful
    assert "half_length_m=0.01" in result.reason and "cannot be built" in result.reason
    assert rig.node.get_parameter("half_length_m").value == 0.5
    response = rig.reset()
    assert response.success and "leg_rest_length_m" in response.message
    assert rig.node.rig.params.leg_rest_length_m == 10.0


def test_unreachable_initial_tilt_is_refused_and_rig_and_parameter_agree(rig: Rig) -> None:
    result = rig.set("initial_tilt_deg", [19.0, 19.0])
    assert not result.successful
    assert "initial_tilt_deg" in result.reason and "no CoG offset" in result.reason
    assert list(rig.node.get_parameter("initial_tilt_deg").value) == TILT_DEG
    assert np.degrees(rig.node.rig.rest_tilt_rad) == pytest.approx(TILT_DEG, abs=1e-6)
    assert rig.reset().success


@pytest.mark.parametrize("error", [StaticsError("no convergence here"), MemoryError()])
def test_reset_that_cannot_build_answers_false_and_keeps_the_old_rig(
    rig: Rig, monkeypatch: pytest.MonkeyPatch, error: Exception
) -> None:
    old = rig.node.rig

    def failing_build(*args: Any, **kwargs: Any) -> CableRig:
        raise error

    monkeypatch.setattr(rig_node, "make_rig", failing_build)
    response = rig.reset()
    assert not response.success
    assert "kept the old rig" in response.message
    assert (str(error) or "MemoryError") in response.message
    assert rig.node.rig is old
    rig.node.advance()  # still stepping
    assert old.time_s == pytest.approx(0.01)


def test_cog_change_keeps_the_initial_tilt_as_a_reset_would(rig: Rig) -> None:
    assert rig.set("cog_offset_m", [0.0, 0.0, -0.3]).successful
    running = rig.node.rig
    assert running.cog_offset_m[2] == -0.3
    assert np.degrees(running.rest_tilt_rad) == pytest.approx(TILT_DEG, abs=1e-6)
    assert running.cog_offset_m == pytest.approx(rig.reset_rig().cog_offset_m, abs=1e-12)
    # A mass change keeps the resolved CoG; switching the tilt off then gives back the
    # cog_offset_m parameter, as a reset does, not that frozen CoG.
    assert rig.set("payload_mass_kg", 60.0).successful
    assert rig.set("initial_tilt_deg", []).successful
    assert rig.node.rig.cog_offset_m == (0.0, 0.0, -0.3) == rig.reset_rig().cog_offset_m
