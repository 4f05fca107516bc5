"""The simulated rig (no ROS): `CableRig` is one row of the batched plant (batch.RigBatch).

Lockstep use (the experiment runner and the node do exactly this)::

    rig = CableRig(RigParams(initial_tilt_deg=(5.8, 2.7)), seed=1)
    rig.command([-0.028, -0.061])
    rig.step(0.01)
    reading_deg = sensor.update(rig.time_s, rig.specific_force_m_s2)
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from cable_rig_sim.actuators import check_targets
from cable_rig_sim.batch import RigBatch
from cable_rig_sim.dynamics import BodyModel
from cable_rig_sim.params import (
    KEEP,
    Keep,
    RigParams,
    Weight,
    corners_m,
    payload_params,
    slider_positions_m,
)
from cable_rig_sim.scene import RigScene
from cable_rig_sim.statics import combined_cog_m, solve_statics

__all__ = ["CableRig", "RigParams"]


class CableRig:
    """Cable-driven parallel mechanism with an eccentric payload on a hoist rope (native engine).

    Starts at rest in the static equilibrium with both units at 0. All outputs are
    evaluated on demand from the current state. A `RigBatch` of one row does the physics.
    ``unit_backlash_mm`` is the lead screws' play (off by default, see RigBatch).
    """

    engine = "native"

    def __init__(self, params: RigParams, seed: int = 0, unit_backlash_mm: float = 0.0) -> None:
        self._seed = int(seed)
        self.unit_backlash_mm = float(unit_backlash_mm)
        self._configure(params)

    def _configure(self, params: RigParams) -> None:
        self._batch = RigBatch([params], [self._seed], unit_backlash_mm=[self.unit_backlash_mm])
        self.params = params
        # The ignore: a tuple of a (3,) row's floats has 3, which mypy cannot count.
        self.cog_offset_m: tuple[float, float, float] = tuple(
            float(c) for c in self._batch.cog_offsets_m[0]
        )  # type: ignore[assignment]
        self.model: BodyModel = self._batch.model.row(0)

    @property
    def mode_frequencies_hz(self) -> np.ndarray:
        """Undamped frequencies of the 4 modes, ascending (2 sway, 2 rocking)."""
        hz: np.ndarray = self.model.mode_frequencies_hz.copy()
        return hz

    @property
    def time_s(self) -> float:
        return self._batch.time_s

    # ----------------------------------------------------------------- commands
    def reset(self) -> None:
        """Back to t = 0, units at 0 and at rest, body at rest in the static equilibrium."""
        self._batch.reset()

    def command(self, target_pos_m: Sequence[float] | np.ndarray) -> np.ndarray:
        """Set absolute targets [unit_x, unit_y] in m; returns the accepted (clamped) target.

        Raises:
            ValueError: not exactly 2 values, or a value is not finite.
        """
        accepted: np.ndarray = self._batch.command(check_targets(target_pos_m)[None])[0]
        return accepted

    def kick(
        self,
        cog_velocity_m_s: Sequence[float] = (0.0, 0.0),
        angular_velocity_rad_s: Sequence[float] = (0.0, 0.0),
    ) -> None:
        """Add an impulse: horizontal CoG velocity and rotation rate (about world x, y)."""
        self._batch.kick(
            np.asarray(cog_velocity_m_s, float)[None],
            np.asarray(angular_velocity_rad_s, float)[None],
        )

    def set_payload(
        self,
        *,
        payload_mass_kg: float | None = None,
        cog_offset_m: Sequence[float] | None = None,
        added_weights: Sequence[Sequence[float]] | None = None,
        initial_tilt_deg: Sequence[float] | Keep | None = KEEP,
    ) -> None:
        """Change the payload while running; the motion continues from the current state.

        The hook position and the body's orientation and their rates are kept, so a new
        centre of gravity leaves the body out of equilibrium and it swings to its new rest
        pose (the payload "becomes slantwise"). Only ``initial_tilt_deg`` given here re-solves
        the payload CoG; otherwise the CoG it produced earlier stays where it is (adding a
        weight tilts the payload) and an explicit ``cog_offset_m`` replaces it.

        Raises:
            ValueError: from RigParams validation, naming the field.
            StaticsError: no CoG gives ``initial_tilt_deg``, or the statics do not converge.
        """
        new_params = self.payload_params(
            payload_mass_kg=payload_mass_kg,
            cog_offset_m=cog_offset_m,
            added_weights=added_weights,
            initial_tilt_deg=initial_tilt_deg,
        )
        old = self._batch
        self._configure(new_params)
        self._batch.adopt(old)

    def payload_params(
        self,
        *,
        payload_mass_kg: float | None = None,
        cog_offset_m: Sequence[float] | None = None,
        added_weights: Sequence[Sequence[float]] | None = None,
        initial_tilt_deg: Sequence[float] | Keep | None = KEEP,
    ) -> RigParams:
        """The parameters ``set_payload`` with these arguments switches to (nothing changes).

        ``CableRig(rig.payload_params(...))`` builds, and so checks, what ``set_payload``
        would build.

        Raises:
            ValueError: from RigParams validation, naming the field.
        """
        return payload_params(
            self.params,
            self.cog_offset_m,
            payload_mass_kg=payload_mass_kg,
            cog_offset_m=cog_offset_m,
            added_weights=added_weights,
            initial_tilt_deg=initial_tilt_deg,
        )

    # ----------------------------------------------------------------- stepping
    def step(self, dt_s: float) -> None:
        """Advance by dt_s in substeps no longer than ``params.physics_dt_s``."""
        if not (math.isfinite(dt_s) and dt_s > 0.0):
            raise ValueError(f"dt_s must be a positive finite number, got {dt_s}")
        self._batch.step(dt_s)

    # ----------------------------------------------------------------- outputs
    @property
    def unit_pos_m(self) -> np.ndarray:
        """Positions [unit_x, unit_y] in m (the motors' encoders, as the joint states)."""
        row: np.ndarray = self._batch.u[0]
        return row.copy()

    @property
    def slider_pos_m(self) -> np.ndarray:
        """Where the sliders are [unit_x, unit_y] in m: the motors' positions less the play."""
        row: np.ndarray = self._batch.slider[0]
        return row.copy()

    @property
    def unit_vel_m_s(self) -> np.ndarray:
        """Velocities [unit_x, unit_y] in m/s."""
        row: np.ndarray = self._batch.v[0]
        return row.copy()

    @property
    def target_pos_m(self) -> np.ndarray:
        """Accepted targets [unit_x, unit_y] in m."""
        row: np.ndarray = self._batch.target[0]
        return row.copy()

    @property
    def rotation_matrix(self) -> np.ndarray:
        """Body -> world rotation (3, 3)."""
        row: np.ndarray = self._batch.rotation_matrix[0]
        return row

    @property
    def true_tilt_rad(self) -> np.ndarray:
        """Ground truth [theta_x, theta_y] in rad: asin of each diagonal's rise."""
        row: np.ndarray = self._batch.true_tilt_rad[0]
        return row.copy()

    @property
    def rest_tilt_rad(self) -> np.ndarray:
        """Tilt [theta_x, theta_y] the body settles to at the current unit positions."""
        row: np.ndarray = self._batch.rest_tilt_rad[0]
        return row

    @property
    def orientation_xyzw(self) -> np.ndarray:
        """Body -> world orientation quaternion [x, y, z, w] (yaw held at 0)."""
        row: np.ndarray = self._batch.orientation_xyzw[0]
        return row

    @property
    def angular_velocity_rad_s(self) -> np.ndarray:
        """Angular velocity in the body frame (3,), via the rotation vector's right Jacobian."""
        row: np.ndarray = self._batch.angular_velocity_rad_s[0]
        return row

    @property
    def acceleration_q(self) -> np.ndarray:
        """Second derivatives of q = [s_x, s_y, r_x, r_y]."""
        row: np.ndarray = self._batch.acceleration_q[0]
        return row

    @property
    def specific_force_m_s2(self) -> np.ndarray:
        """Specific force a - g at the inclinometer mount (top-surface centre), body frame."""
        row: np.ndarray = self._batch.specific_force_m_s2[0]
        return row.copy()

    @property
    def mechanical_energy_j(self) -> float:
        """Kinetic plus potential energy of the load relative to its current rest pose."""
        return float(self._batch.mechanical_energy_j[0])

    def rest_pose_at(self, slider_m: Sequence[float] | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rest tilt [theta_x, theta_y] (rad) and leg tensions [A, B, C, D] (N) at these
        slider positions, from the statics; the rig's state is not touched."""
        pose = solve_statics(self.params, np.asarray(slider_m, float), self.cog_offset_m)
        return pose.tilt_rad[0].copy(), pose.leg_tension_n[0].copy()

    @property
    def leg_tensions_n(self) -> np.ndarray:
        """Static leg tensions [A, B, C, D] in N at the current slider positions (0 = slack)."""
        pose = solve_statics(self.params, self.slider_pos_m, self.cog_offset_m)
        tension_n: np.ndarray = pose.leg_tension_n[0]
        return tension_n

    @property
    def added_weights(self) -> tuple[Weight, ...]:
        """Added weights currently carried (mass_kg, x_m, y_m, z_m)."""
        return self.params.added_weights

    def scene(self) -> RigScene:
        """Where the parts are now (world frame: trolley at the origin, z up).

        The body turns by the dynamics' rotation about the hook, which sits where the
        tracked statics put it in the body frame and where the dynamics put it in the world
        (the inextensible rope fixes its height); the legs' tensions are the tracked
        statics' (those of `leg_tensions_n`, without solving again).
        """
        p, batch = self.params, self._batch
        rotation = self.rotation_matrix
        hook_xy = batch.hook_xy_m[0]
        hook = np.array([*hook_xy, -math.sqrt(p.rope_length_m**2 - hook_xy @ hook_xy)])
        origin = hook - rotation @ batch.rest_hook_m[0]

        def world(body_m: np.ndarray) -> np.ndarray:
            placed: np.ndarray = origin + body_m @ rotation.T
            return placed

        slider = self.slider_pos_m
        weights = np.array([w[1:] for w in p.added_weights], float).reshape(-1, 3)
        bridle = batch.bridle
        return RigScene(
            origin_m=origin,
            orientation_xyzw=self.orientation_xyzw,
            rotation=rotation,
            hook_m=hook,
            trolley_m=np.zeros(3),
            corners_m=world(corners_m(p)),
            leg_tensions_n=bridle.tensions_n(batch.rest_hook_m, bridle.lengths_m(batch.slider))[0],
            sliders_m=world(slider_positions_m(p, slider)),
            cog_m=world(combined_cog_m(p, self.cog_offset_m, slider)[0]),
            weights_m=world(weights),
            half_size_m=np.array([p.half_length_m, p.half_width_m]),
            payload_cog_body_m=np.array(self.cog_offset_m),
            true_tilt_rad=self.true_tilt_rad,
            load_weight_n=float(bridle.weight_n[0]),
        )
