"""The simulated rig: statics table + hanging-load dynamics + linear motion units (no ROS).

Lockstep use (the experiment runner and the node do exactly this)::

    rig = CableRig(RigParams(initial_tilt_deg=(5.8, 2.7)), seed=1)
    rig.command([-0.028, -0.061])
    rig.step(0.01)
    reading_deg = sensor.update(rig.time_s, rig.specific_force_m_s2)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from cable_rig_sim.actuators import unit_step
from cable_rig_sim.dynamics import BodyModel, Discretisation, build_body_model, discretise
from cable_rig_sim.params import RigParams, Weight
from cable_rig_sim.statics import (
    StaticsTable,
    combined_cog_m,
    resolve_cog_offset,
    solve_statics,
    tilt_from_up,
)

__all__ = ["CableRig", "RigParams"]

_KEEP = object()  # set_payload: "leave initial_tilt_deg as it is"
_Q = np.array([[0.0, -1.0], [1.0, 0.0]])


class CableRig:
    """Cable-driven parallel mechanism with an eccentric payload on a hoist rope.

    Starts at rest in the static equilibrium with both units at 0. All outputs are
    properties evaluated on demand from the current state.
    """

    def __init__(self, params: RigParams, seed: int = 0) -> None:
        self._seed = int(seed)
        self._configure(params)
        self.reset()

    # ----------------------------------------------------------------- configuration
    def _configure(self, params: RigParams) -> None:
        self.params = params
        self.cog_offset_m = resolve_cog_offset(params)
        self.table = StaticsTable(params, self.cog_offset_m)
        self.model: BodyModel = build_body_model(params, self.cog_offset_m)
        cog_body_m = combined_cog_m(params, self.cog_offset_m, np.zeros(2))[0]
        self._mount_from_cog_m = tuple((-cog_body_m).tolist())  # mount at the body origin
        self._disc_cache: dict[float, tuple[Discretisation, np.ndarray]] = {}
        accel = discretise(self.model, params.physics_dt_s)
        self._accel_x, self._accel_w = accel.accel[:, :8], accel.accel[:, 8:]
        self._accel_f = accel.accel_f

    def _discretisation(self, h_s: float) -> tuple[Discretisation, np.ndarray]:
        key = round(h_s, 12)
        if key not in self._disc_cache:
            d = discretise(self.model, h_s)
            self._disc_cache[key] = (d, np.hstack([d.gamma_w, d.gamma_dw, d.gamma_f]))
        return self._disc_cache[key]

    @property
    def mode_frequencies_hz(self) -> np.ndarray:
        """Undamped frequencies of the 4 modes, ascending (2 sway, 2 rocking)."""
        return self.model.mode_frequencies_hz.copy()

    # ----------------------------------------------------------------- commands
    def reset(self) -> None:
        """Back to t = 0, units at 0 and at rest, body at rest in the static equilibrium."""
        self.time_s = 0.0
        self._rng = np.random.default_rng(self._seed)
        self._u = [0.0, 0.0]
        self._v = [0.0, 0.0]
        self._target = [0.0, 0.0]
        self._w = self.table.rotation(0.0, 0.0)
        self._x = np.array([0.0, 0.0, self._w[0], self._w[1], 0.0, 0.0, 0.0, 0.0])
        self._force_n = np.zeros(2)
        self._version = 0
        self._cache: dict[str, np.ndarray] = {}

    def command(self, target_pos_m: Sequence[float] | np.ndarray) -> np.ndarray:
        """Set absolute targets [unit_x, unit_y] in m; returns the accepted (clamped) target.

        Raises:
            ValueError: not exactly 2 values, or a value is not finite.
        """
        target = np.asarray(target_pos_m, dtype=float)
        if target.shape != (2,):
            raise ValueError(f"expected 2 targets [unit_x, unit_y] in m, got shape {target.shape}")
        if not np.all(np.isfinite(target)):
            raise ValueError(f"targets must be finite, got {target.tolist()}")
        stroke = self.params.unit_stroke_m
        accepted = np.clip(target, -stroke, stroke)
        self._target = [float(accepted[0]), float(accepted[1])]
        return accepted

    def kick(
        self,
        cog_velocity_m_s: Sequence[float] = (0.0, 0.0),
        angular_velocity_rad_s: Sequence[float] = (0.0, 0.0),
    ) -> None:
        """Add an impulse: horizontal CoG velocity and rotation rate (about world x, y)."""
        self._x[4:6] += np.asarray(cog_velocity_m_s, float)
        self._x[6:8] += np.asarray(angular_velocity_rad_s, float)
        self._touch()

    def set_payload(
        self,
        *,
        payload_mass_kg: float | None = None,
        cog_offset_m: Sequence[float] | None = None,
        added_weights: Sequence[Sequence[float]] | None = None,
        initial_tilt_deg: object = _KEEP,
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
        hook, hook_rate = self._hook_state()
        self._configure(new_params)
        w = self.table.rotation(*self._u)
        w_rate = self._rest_rotation_rate()
        length = self.model.hook_above_cog_m
        r, r_rate = self._x[2:4], self._x[6:8]
        self._x[0:2] = hook + length * _Q @ (r - w)
        self._x[4:6] = hook_rate + length * _Q @ (r_rate - w_rate)
        self._w = w
        self._touch()

    def payload_params(
        self,
        *,
        payload_mass_kg: float | None = None,
        cog_offset_m: Sequence[float] | None = None,
        added_weights: Sequence[Sequence[float]] | None = None,
        initial_tilt_deg: object = _KEEP,
    ) -> RigParams:
        """The parameters ``set_payload`` with these arguments switches to (nothing changes).

        ``CableRig(rig.payload_params(...))`` builds, and so checks, what ``set_payload``
        would build.

        Raises:
            ValueError: from RigParams validation, naming the field.
        """
        changes: dict[str, object] = {}
        if initial_tilt_deg is _KEEP:
            # Freeze the resolved CoG: the payload itself does not move when weights change.
            changes["initial_tilt_deg"] = None
            changes["cog_offset_m"] = self.cog_offset_m
        else:
            changes["initial_tilt_deg"] = (
                None if initial_tilt_deg is None else tuple(float(t) for t in initial_tilt_deg)  # type: ignore[attr-defined]
            )
        if payload_mass_kg is not None:
            changes["payload_mass_kg"] = float(payload_mass_kg)
        if cog_offset_m is not None:
            changes["cog_offset_m"] = tuple(float(c) for c in cog_offset_m)
        if added_weights is not None:
            changes["added_weights"] = tuple(tuple(float(v) for v in w) for w in added_weights)
        return replace(self.params, **changes)  # validates

    def _hook_state(self) -> tuple[np.ndarray, np.ndarray]:
        length = self.model.hook_above_cog_m
        w = np.asarray(self._w)
        hook = self._x[0:2] - length * _Q @ (self._x[2:4] - w)
        rate = self._x[4:6] - length * _Q @ (self._x[6:8] - self._rest_rotation_rate())
        return hook, rate

    def _rest_rotation_rate(self) -> np.ndarray:
        eps = 1e-4  # s; finite difference of the table along the unit velocities
        ux, uy = self._u
        now = np.asarray(self.table.rotation(ux, uy))
        ahead = np.asarray(self.table.rotation(ux + self._v[0] * eps, uy + self._v[1] * eps))
        return (ahead - now) / eps

    # ----------------------------------------------------------------- stepping
    def step(self, dt_s: float) -> None:
        """Advance by dt_s in substeps no longer than ``params.physics_dt_s``."""
        if not (math.isfinite(dt_s) and dt_s > 0.0):
            raise ValueError(f"dt_s must be a positive finite number, got {dt_s}")
        p = self.params
        n = max(1, math.ceil(dt_s / p.physics_dt_s - 1e-9))
        h = dt_s / n
        disc, gamma = self._discretisation(h)
        phi = disc.phi
        vmax, amax, stroke = p.unit_speed_limit_mps, p.unit_accel_limit_mps2, p.unit_stroke_m
        wind = p.wind_force_std_n
        (ux, uy), (vx, vy), (tx, ty) = self._u, self._v, self._target
        w0, w1 = self._w
        x = self._x
        fx = fy = 0.0
        for _ in range(n):
            ux, vx = unit_step(ux, vx, tx, h, vmax, amax)
            uy, vy = unit_step(uy, vy, ty, h, vmax, amax)
            # Hard stop at the stroke ends (the profile never reaches it for clamped targets).
            ux, uy = min(max(ux, -stroke), stroke), min(max(uy, -stroke), stroke)
            n0, n1 = self.table.rotation(ux, uy)
            if wind > 0.0:
                fx, fy = self._rng.normal(0.0, wind, 2)
            x = phi @ x + gamma @ np.array([w0, w1, n0 - w0, n1 - w1, fx, fy])
            w0, w1 = n0, n1
        self._x = x
        self._u, self._v, self._w = [ux, uy], [vx, vy], (w0, w1)
        self._force_n = np.array([fx, fy])
        self.time_s += dt_s
        self._touch()

    def _touch(self) -> None:
        self._version += 1
        self._cache = {}

    # ----------------------------------------------------------------- outputs
    @property
    def unit_pos_m(self) -> np.ndarray:
        """Positions [unit_x, unit_y] in m."""
        return np.array(self._u)

    @property
    def unit_vel_m_s(self) -> np.ndarray:
        """Velocities [unit_x, unit_y] in m/s."""
        return np.array(self._v)

    @property
    def target_pos_m(self) -> np.ndarray:
        """Accepted targets [unit_x, unit_y] in m."""
        return np.array(self._target)

    @property
    def rotation_matrix(self) -> np.ndarray:
        """Body -> world rotation (3, 3)."""
        if "rot" not in self._cache:
            self._cache["rot"] = np.array(_rotation(float(self._x[2]), float(self._x[3])))
        return self._cache["rot"]

    @property
    def true_tilt_rad(self) -> np.ndarray:
        """Ground truth [theta_x, theta_y] in rad: asin of each diagonal's rise."""
        if "tilt" not in self._cache:
            self._cache["tilt"] = tilt_from_up(self.params, self.rotation_matrix[2])
        return self._cache["tilt"].copy()

    @property
    def rest_tilt_rad(self) -> np.ndarray:
        """Tilt [theta_x, theta_y] the body settles to at the current unit positions."""
        up = np.array(_rotation(self._w[0], self._w[1])[2])
        return tilt_from_up(self.params, up)

    @property
    def orientation_xyzw(self) -> np.ndarray:
        """Body -> world orientation quaternion [x, y, z, w] (yaw held at 0)."""
        rx, ry = self._x[2], self._x[3]
        angle = math.hypot(rx, ry)
        s = 0.5 if angle < 1e-12 else math.sin(0.5 * angle) / angle
        return np.array([rx * s, ry * s, 0.0, math.cos(0.5 * angle)])

    @property
    def angular_velocity_rad_s(self) -> np.ndarray:
        """Angular velocity in the body frame (3,), via the rotation vector's right Jacobian."""
        a, b, _, _, ad, bd = self._x[2:8].tolist()
        return np.array(_body_rate(a, b, ad, bd))

    @property
    def acceleration_q(self) -> np.ndarray:
        """Second derivatives of q = [s_x, s_y, r_x, r_y]."""
        if "qdd" not in self._cache:
            acc = self._accel_x @ self._x + self._accel_w @ np.asarray(self._w)
            if self.params.wind_force_std_n > 0.0:
                acc += self._accel_f @ self._force_n
            self._cache["qdd"] = acc
        return self._cache["qdd"]

    @property
    def specific_force_m_s2(self) -> np.ndarray:
        """Specific force a - g at the inclinometer mount (top-surface centre), body frame."""
        if "sf" not in self._cache:
            self._cache["sf"] = np.array(self._specific_force())
        return self._cache["sf"].copy()

    def _specific_force(self) -> tuple[float, float, float]:
        # Plain floats: this runs once per step in the lockstep loop, where numpy's
        # small-array overhead would cost more than the physics substeps.
        a, b, _, _, ad, bd = self._x[2:8].tolist()
        r = _rotation(a, b)
        sxdd, sydd, axdd, aydd = self.acceleration_q.tolist()
        gx, gy, gz = self._mount_from_cog_m
        cx = r[0][0] * gx + r[0][1] * gy + r[0][2] * gz  # G -> mount, world frame
        cy = r[1][0] * gx + r[1][1] * gy + r[1][2] * gz
        cz = r[2][0] * gx + r[2][1] * gy + r[2][2] * gz
        wbx, wby, wbz = _body_rate(a, b, ad, bd)
        wx = r[0][0] * wbx + r[0][1] * wby + r[0][2] * wbz
        wy = r[1][0] * wbx + r[1][1] * wby + r[1][2] * wbz
        wz = r[2][0] * wbx + r[2][1] * wby + r[2][2] * wbz
        # a = s'' + alpha x c + omega x (omega x c), alpha = (r_x'', r_y'', 0)
        vx, vy, vz = wy * cz - wz * cy, wz * cx - wx * cz, wx * cy - wy * cx
        ax = sxdd + aydd * cz + (wy * vz - wz * vy)
        ay = sydd - axdd * cz + (wz * vx - wx * vz)
        az = axdd * cy - aydd * cx + (wx * vy - wy * vx) + self.params.gravity_m_s2
        return (
            r[0][0] * ax + r[1][0] * ay + r[2][0] * az,
            r[0][1] * ax + r[1][1] * ay + r[2][1] * az,
            r[0][2] * ax + r[1][2] * ay + r[2][2] * az,
        )

    @property
    def mechanical_energy_j(self) -> float:
        """Kinetic plus potential energy of the load relative to its current rest pose."""
        q, qd = self._x[:4].copy(), self._x[4:]
        q[2:] -= np.asarray(self._w)
        m = self.model
        return float(0.5 * qd @ m.mass_matrix @ qd + 0.5 * q @ m.stiffness @ q)

    @property
    def leg_tensions_n(self) -> np.ndarray:
        """Static leg tensions [A, B, C, D] in N at the current unit positions (0 = slack)."""
        pose = solve_statics(self.params, np.array(self._u), self.cog_offset_m)
        return pose.leg_tension_n[0]

    @property
    def added_weights(self) -> tuple[Weight, ...]:
        """Added weights currently carried (mass_kg, x_m, y_m, z_m)."""
        return self.params.added_weights


def _rotation_coefficients(a: float, b: float) -> tuple[float, float, float]:
    """sin(t)/t, (1-cos t)/t^2, (t-sin t)/t^3 for the rotation vector (a, b, 0), t = |.|."""
    t2 = a * a + b * b
    if t2 < 1e-8:  # series: the closed forms lose all digits near 0
        return 1.0 - t2 / 6.0, 0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0
    t = math.sqrt(t2)
    return math.sin(t) / t, (1.0 - math.cos(t)) / t2, (t - math.sin(t)) / (t2 * t)


def _rotation(a: float, b: float) -> list[list[float]]:
    """Rodrigues' formula for the yaw-free rotation vector (a, b, 0), rows of R."""
    s, c1, _ = _rotation_coefficients(a, b)
    return [
        [1.0 - c1 * b * b, c1 * a * b, s * b],
        [c1 * a * b, 1.0 - c1 * a * a, -s * a],
        [-s * b, s * a, 1.0 - c1 * (a * a + b * b)],
    ]


def _body_rate(a: float, b: float, ad: float, bd: float) -> tuple[float, float, float]:
    """Body angular velocity J_r(phi) phi' for phi = (a, b, 0), phi' = (ad, bd, 0)."""
    _, c1, c2 = _rotation_coefficients(a, b)
    return (
        ad + c2 * (-b * b * ad + a * b * bd),
        bd + c2 * (a * b * ad - a * a * bd),
        -c1 * (a * bd - b * ad),
    )
