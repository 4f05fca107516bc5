"""The rig on MuJoCo: the same interface as `CableRig`, the mechanics MuJoCo's own.

Boundary (docs/rig.md "Two engines"): this engine shares with the native one the parameters
(`params`), the units' position loop and lead-screw play (`actuators`); it imports none of
the native statics, dynamics or batch code. Its statics are the zero of MuJoCo's own forces
(passive tendon springs against gravity, found by Newton's method on the table's pose); its
modes come from MuJoCo's mass matrix and the finite-difference stiffness of its forces.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence

import mujoco
import numpy as np

from cable_rig_sim import mujoco_model
from cable_rig_sim.actuators import backlash, check_backlash_mm, check_targets, unit_step
from cable_rig_sim.params import (
    KEEP,
    Keep,
    RigParams,
    StaticsError,
    Weight,
    diagonals,
    payload_params,
    slider_positions_m,
    total_mass_kg,
)
from cable_rig_sim.scene import RigScene

# Degrees of freedom: rope_x, rope_y (hinges at the trolley), then the table's free joint:
# linear velocity of the body origin in world axes (2, 3, 4), angular in body axes (5, 6, 7).
_TRANS = slice(2, 5)
_ROT = slice(5, 8)
# Off inside a step: the sensors (read in a substep's last MuJoCo step only) and the
# constraint solver (the model has no contacts, limits or equalities).
_SENSORS = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
_SKIPPED_IN_STEPS = _SENSORS | mujoco.mjtDisableBit.mjDSBL_CONSTRAINT


def _quat_wxyz(rotvec: np.ndarray) -> np.ndarray:
    angle = float(np.linalg.norm(rotvec))
    if angle < 1e-300:
        return np.array([1.0, 0.0, 0.0, 0.0])
    axis = rotvec / angle
    return np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * axis])


def _units(
    u_m: np.ndarray,
    v_m_s: np.ndarray,
    slider_m: np.ndarray,
    target_m: np.ndarray,
    h_s: float,
    speed_limit_m_s: np.ndarray | float,
    accel_limit_m_s2: np.ndarray | float,
    play_m: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The units' position loop and lead-screw play over one substep, elementwise: new
    motor positions, velocities and slider positions."""
    u, v = unit_step(u_m, v_m_s, target_m, h_s, speed_limit_m_s, accel_limit_m_s2)
    return u, v, backlash(slider_m, u, play_m)


def _rows(ids: list[int]) -> slice:
    """The slice of consecutive rows ``ids``."""
    if ids != list(range(ids[0], ids[0] + len(ids))):
        raise AssertionError(f"rows {ids} are not consecutive")
    return slice(ids[0], ids[0] + len(ids))


class MujocoRig:
    """Cable-driven parallel mechanism with an eccentric payload, simulated by MuJoCo.

    Starts at rest in its static equilibrium with both units at 0, as `CableRig` does.
    """

    engine = "mujoco"

    def __init__(self, params: RigParams, seed: int = 0, unit_backlash_mm: float = 0.0) -> None:
        self._seed = int(seed)
        self.unit_backlash_mm = float(check_backlash_mm([unit_backlash_mm])[0])
        self._configure(params)
        self.reset()

    # ----------------------------------------------------------------- building
    def _configure(self, params: RigParams) -> None:
        self.params = params
        cog = np.asarray(params.cog_offset_m, float)
        self.model = mujoco.MjModel.from_xml_string(mujoco_model.mjcf(params, params.cog_offset_m))
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._table = m.body("table").id
        self._slider_sites = [m.site(f"slider_{a}").id for a in "xy"]
        self._slider_bodies = (
            [m.body(f"slider_mass_{a}").id for a in "xy"] if params.slider_mass_kg > 0 else []
        )
        # Sites and inertial frames that coincide with their body's frame at compile time are
        # flagged "same frame" and their offsets ignored: these move, so clear the flags.
        m.site_sameframe[self._slider_sites] = 0
        # The sliders' rows as slices (the two are declared one after the other): a write to
        # a slice costs a fraction of a fancy-indexed one, and this runs every MuJoCo step.
        self._site_rows = _rows(self._slider_sites)
        self._body_rows = _rows(self._slider_bodies) if self._slider_bodies else None
        m.body_sameframe[self._table] = 0
        self._legs = _rows([m.tendon(f"leg_{c}").id for c in mujoco_model.CORNERS])
        self._bind()  # before anything below moves the sliders
        self._accel = m.sensor("inclinometer").adr[0]
        self._hook_site = m.site("hook").id
        self._rope = m.body("rope").id
        self._corner_sites = [m.site(f"corner_{c}").id for c in mujoco_model.CORNERS]
        self._weight_bodies = [m.body(f"weight_{i}").id for i in range(len(params.added_weights))]
        self._scene_data = mujoco.MjData(m)
        self._leg_rest_m = params.leg_rest_length_m + params.half_diagonal_m
        self._leg_damping = mujoco_model.leg_damping_n_s_per_m(params)
        self._diag = np.stack(diagonals(params))  # rows e1, e2
        self._slider_dirs = slider_positions_m(params, np.ones(2))  # per metre
        if params.initial_tilt_deg is not None:
            cog[:2] = self._cog_for_tilt(np.radians(params.initial_tilt_deg), cog)
        self.cog_offset_m: tuple[float, float, float] = (
            float(cog[0]),
            float(cog[1]),
            float(cog[2]),
        )
        self._rest_qpos = self._equilibrium(np.zeros(2))
        self._set_damping()

    _VIEWS = ("_opt", "_site_view", "_body_view", "_leg_length", "_leg_damper")

    def _bind(self) -> None:
        """Views into the model and data that every MuJoCo step touches, made once: each
        attribute access of the bindings builds a new wrapper or array (about a
        microsecond), which the stepping loop would pay tens of times per substep. A copy
        or an unpickled rig makes its own (``__setstate__``): a copied view would be into
        nothing that steps."""
        m, d = self.model, self.data
        self._opt = m.opt
        self._site_view = m.site_pos[self._site_rows]
        self._body_view = m.body_pos[self._body_rows] if self._body_rows is not None else None
        self._leg_length = d.ten_length[self._legs]
        self._leg_damper = m.tendon_damping[self._legs]
        self._substep_cache: dict[float, tuple[int, float]] = {}

    def __getstate__(self) -> dict[str, object]:
        return {k: v for k, v in self.__dict__.items() if k not in self._VIEWS}

    def __setstate__(self, state: dict[str, object]) -> None:
        self.__dict__.update(state)
        self._bind()

    def _set_sliders(self, slider_m: np.ndarray) -> None:
        self._place_sliders(slider_positions_m(self.params, slider_m))

    def _place_sliders(self, pos: np.ndarray) -> None:
        """Slider sites (and their masses) at body-frame positions pos (2, 3)."""
        self._site_view[:] = pos
        if self._body_view is not None:
            self._body_view[:] = pos

    def _generalised_force(self, qpos: np.ndarray) -> np.ndarray:
        """Passive (tendon) minus bias (gravity) forces at rest in configuration qpos."""
        d = self.data
        d.qpos[:] = qpos
        d.qvel[:] = 0.0
        mujoco.mj_forward(self.model, d)
        force: np.ndarray = d.qfrc_passive - d.qfrc_bias
        return force.copy()

    def _table_qpos(self, x: np.ndarray) -> np.ndarray:
        """Rope vertical (it is at rest), table at position x[:3], yaw-free rotation x[3:]."""
        qpos = np.zeros(self.model.nq)
        qpos[2:5] = x[:3]
        qpos[5:9] = _quat_wxyz(np.array([x[3], x[4], 0.0]))
        return qpos

    def _equilibrium(self, slider_m: np.ndarray, x0: np.ndarray | None = None) -> np.ndarray:
        """The rest configuration (qpos) at these slider positions: MuJoCo's forces balance.

        Newton's method with a finite-difference Jacobian and a backtracking line search on
        the five table coordinates (yaw has no stiffness and stays 0); the hook hangs straight
        below the trolley, as it must with no net horizontal force.

        Raises:
            StaticsError: no balance within 200 iterations.
        """
        self._set_sliders(np.asarray(slider_m, float))
        p = self.params
        if x0 is None:
            x0 = np.array([0.0, 0.0, -p.rope_length_m - p.apex_height_m, 0.0, 0.0])
        rows = [2, 3, 4, 5, 6]  # forces along x, y, z and torques about body x, y
        x = x0.copy()

        def residual(v: np.ndarray) -> np.ndarray:
            r: np.ndarray = self._generalised_force(self._table_qpos(v))[rows]
            return r

        r = residual(x)
        weight_n = total_mass_kg(p) * p.gravity_m_s2
        for _ in range(200):
            if np.max(np.abs(r)) < 1e-9 * weight_n:
                return self._table_qpos(x)
            jac = np.empty((5, 5))
            for j, h in enumerate((1e-7, 1e-7, 1e-7, 1e-8, 1e-8)):
                e = np.zeros(5)
                e[j] = h
                jac[:, j] = (residual(x + e) - residual(x - e)) / (2 * h)
            try:
                step = np.linalg.solve(jac, -r)
            except np.linalg.LinAlgError:
                break
            # A trust region of 5 mm and 5 mrad: where a leg goes slack the linear model
            # changes, and a full step from the other side of the kink can overshoot.
            step *= min(1.0, 0.005 / max(float(np.max(np.abs(step))), 1e-300))
            t = 1.0
            while t > 1e-4:
                trial = residual(x + t * step)
                if np.linalg.norm(trial) < np.linalg.norm(r):
                    x, r = x + t * step, trial
                    break
                t *= 0.5
            else:
                break
        if np.max(np.abs(r)) < 1e-6 * weight_n:  # converged as far as rounding allows
            return self._table_qpos(x)
        raise StaticsError(
            f"MuJoCo statics: no equilibrium at sliders {np.asarray(slider_m).tolist()} m "
            f"(force residual {np.max(np.abs(r)):.3g} N)"
        )

    def _continued_equilibrium(self, slider_m: np.ndarray) -> np.ndarray:
        """The rest configuration at slider_m, reached from the one at 0 by MuJoCo itself.

        Moving the sliders with the table held would stretch one leg by the whole move and
        slacken others, a pose where Newton's linear model is far off; so MuJoCo first lets
        the table settle (heavily damped, hook held below the trolley), then Newton polishes.
        """
        qpos = self._relax(slider_m, self._rest_qpos)
        x0 = np.concatenate([qpos[2:5], self._rotvec_xy(qpos)])
        return self._equilibrium(slider_m, x0)

    def _relax(self, slider_m: np.ndarray, qpos: np.ndarray, seconds: float = 3.0) -> np.ndarray:
        """MuJoCo's motion from qpos under strong damping, hook held, for ``seconds``."""
        m, d = self.model, self.data
        p = self.params
        saved = m.dof_damping.copy(), m.opt.timestep
        mass = total_mass_kg(p)
        lever = p.apex_height_m - p.cog_offset_m[2]
        inertia = mass * max(p.payload_gyration_radius_m) ** 2 + mass * lever**2
        m.dof_damping[_TRANS] = 2.0 * math.sqrt(4.0 * p.leg_stiffness_n_per_m * mass)
        m.dof_damping[_ROT] = 2.0 * math.sqrt(mass * p.gravity_m_s2 * lever * inertia)
        m.opt.timestep = mujoco_model.timestep_s(p)
        self._set_sliders(slider_m)
        d.qpos[:], d.qvel[:] = qpos, 0.0
        try:
            for _ in range(round(seconds / m.opt.timestep)):
                mujoco.mj_step(m, d)
                d.qpos[:2] = d.qvel[:2] = 0.0
            qpos_rest: np.ndarray = d.qpos.copy()
            return qpos_rest
        finally:
            m.dof_damping[:], m.opt.timestep = saved

    @staticmethod
    def _rotvec_xy(qpos: np.ndarray) -> np.ndarray:
        w, x, y, _ = qpos[5:9]
        s = math.sqrt(x * x + y * y)
        angle = 2.0 * math.atan2(s, w)
        return np.zeros(2) if s < 1e-300 else np.array([x, y]) * (angle / s)

    def _tilt_of_qpos(self, qpos: np.ndarray) -> np.ndarray:
        w, x, y, z = qpos[5:9]
        # Third row of the body -> world rotation: world up in body axes.
        up = np.array([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)])
        tilt: np.ndarray = np.arcsin(np.array([self._diag[1] @ up, self._diag[0] @ up]))
        return tilt

    def _cog_for_tilt(self, target_rad: np.ndarray, cog: np.ndarray) -> np.ndarray:
        """Payload CoG x, y whose rest tilt with the units at 0 is target_rad (Newton, FD)."""
        table = self._table
        p = self.params
        rho = p.apex_height_m - cog[2]
        # Linear start: G straight below a hook above the table centre.
        basis = np.stack([self._diag[1][:2], self._diag[0][:2]])
        gxy = np.linalg.solve(basis, -rho * np.sin(target_rad))

        def tilt(g: np.ndarray) -> np.ndarray:
            self.model.body_ipos[table, :2] = g
            return self._tilt_of_qpos(self._equilibrium(np.zeros(2)))

        for _ in range(20):
            t0 = tilt(gxy)
            err = t0 - target_rad
            if np.max(np.abs(err)) < 1e-10:
                return gxy
            jac = np.column_stack([(tilt(gxy + e) - t0) / 1e-5 for e in np.eye(2) * 1e-5])
            gxy = gxy - np.linalg.solve(jac, err)
        raise StaticsError(f"no CoG offset gives initial_tilt_deg={p.initial_tilt_deg}")

    def _stiffness(self) -> tuple[np.ndarray, np.ndarray]:
        """Mass matrix and stiffness (-d force / d q, tangent space) at the rest pose."""
        m, d = self.model, self.data
        nv = m.nv
        k = np.zeros((nv, nv))
        for j in range(nv):
            cols = []
            for sign in (1.0, -1.0):
                qpos = self._rest_qpos.copy()
                dq = np.zeros(nv)
                dq[j] = sign * 1e-6
                mujoco.mj_integratePos(m, qpos, dq, 1.0)
                cols.append(self._generalised_force(qpos))
            k[:, j] = -(cols[0] - cols[1]) / 2e-6
        self._generalised_force(self._rest_qpos)
        full = np.zeros((nv, nv))
        mujoco.mj_fullM(m, full, d.qM)
        return full, 0.5 * (k + k.T)

    def _modes(self) -> tuple[np.ndarray, np.ndarray]:
        """Undamped frequencies (rad/s) and mass-normalised shapes of sway and rocking."""
        mass, stiff = self._stiffness()
        chol = np.linalg.cholesky(mass)
        inv = np.linalg.inv(chol)
        lam, vec = np.linalg.eigh(inv @ stiff @ inv.T)
        shapes = inv.T @ vec
        # Skip yaw (no stiffness: below 0.01 Hz); the next four are sway and rocking, the
        # rest the load bouncing on the legs and the hook on them (tens of Hz and more).
        order = [i for i in np.argsort(lam) if lam[i] > (2.0 * math.pi * 0.01) ** 2][:4]
        return np.sqrt(lam[order]), shapes[:, order]

    def _set_damping(self) -> None:
        """Dampers on the table's free joint giving the sway and rocking damping ratios.

        The ratios are parameters; MuJoCo damps joints, not modes. With C diagonal (c_t on
        the translations, c_r on the rotations) a mode's ratio is phi^T C phi / (2 omega),
        so c_t and c_r follow from MuJoCo's own mode shapes, two equations in two unknowns.
        """
        omega, shapes = self._modes()
        self._omega = omega
        trans = np.sum(shapes[_TRANS] ** 2, axis=0)
        rot = np.sum(shapes[_ROT] ** 2, axis=0)
        p = self.params
        zeta = np.array([p.sway_damping_ratio, p.rocking_damping_ratio])
        a = np.array([[trans[:2].mean(), rot[:2].mean()], [trans[2:].mean(), rot[2:].mean()]])
        rhs = 2.0 * zeta * np.array([omega[:2].mean(), omega[2:].mean()])
        c = np.maximum(np.linalg.solve(a, rhs), 0.0)
        self.model.dof_damping[_TRANS] = c[0]
        self.model.dof_damping[_ROT] = c[1]

    def mjcf(self) -> str:
        """This rig's MJCF: its payload CoG as resolved, its rest pose as keyframe "rest"."""
        return mujoco_model.mjcf(self.params, self.cog_offset_m, self._rest_qpos.tolist())

    def replica(self, seed: int, unit_backlash_mm: float = 0.0) -> MujocoRig:
        """A rig of the same params from this one's model and statics (no solving), with
        its own seed and play, at t = 0. Call it before stepping this rig: stepping
        changes the model's slider sites and leg damping, which `reset` restores only in
        part (the damping follows the legs again from the first step)."""
        twin = copy.deepcopy(self)
        twin._seed = int(seed)
        twin.unit_backlash_mm = float(check_backlash_mm([unit_backlash_mm])[0])
        twin.reset()
        return twin

    # ----------------------------------------------------------------- state
    @property
    def mode_frequencies_hz(self) -> np.ndarray:
        """Undamped frequencies of sway (2) and rocking (2), ascending, from MuJoCo."""
        hz: np.ndarray = self._omega / (2.0 * math.pi)
        return hz

    @property
    def time_s(self) -> float:
        return self._time_s

    def reset(self) -> None:
        """Back to t = 0, units at 0 and at rest, body at rest in the static equilibrium."""
        self._time_s = 0.0
        self._u = np.zeros(2)
        self._v = np.zeros(2)
        self._slider = np.zeros(2)
        self._target = np.zeros(2)
        self._rng = np.random.default_rng(self._seed)
        self._set_sliders(self._slider)
        self.data.qpos[:] = self._rest_qpos
        self.data.qvel[:] = 0.0
        self.data.xfrc_applied[:] = 0.0
        mujoco.mj_forward(self.model, self.data)
        self._rest_cache: tuple[np.ndarray, np.ndarray] | None = None

    def command(self, target_pos_m: Sequence[float] | np.ndarray) -> np.ndarray:
        """Set absolute targets [unit_x, unit_y] in m; returns the accepted (clamped) target.

        Raises:
            ValueError: not exactly 2 values, or a value is not finite.
        """
        stroke = self.params.unit_stroke_m
        self._target = np.clip(check_targets(target_pos_m), -stroke, stroke)
        return self._target.copy()

    def kick(
        self,
        cog_velocity_m_s: Sequence[float] = (0.0, 0.0),
        angular_velocity_rad_s: Sequence[float] = (0.0, 0.0),
    ) -> None:
        """Add an impulse: horizontal CoG velocity and rotation rate (about world x, y)."""
        d = self.data
        rot = d.xmat[self._table].reshape(3, 3)
        d_omega = np.array([*angular_velocity_rad_s, 0.0])  # world axes
        origin_from_cog = d.xpos[self._table] - d.subtree_com[self._table]
        d.qvel[_TRANS] += np.array([*cog_velocity_m_s, 0.0]) + np.cross(d_omega, origin_from_cog)
        d.qvel[_ROT] += rot.T @ d_omega  # the free joint's rotation rate is in body axes
        mujoco.mj_forward(self.model, d)

    def payload_params(
        self,
        *,
        payload_mass_kg: float | None = None,
        cog_offset_m: Sequence[float] | None = None,
        added_weights: Sequence[Sequence[float]] | None = None,
        initial_tilt_deg: Sequence[float] | Keep | None = KEEP,
    ) -> RigParams:
        """The parameters ``set_payload`` with these arguments switches to (see CableRig)."""
        return payload_params(
            self.params,
            self.cog_offset_m,
            payload_mass_kg=payload_mass_kg,
            cog_offset_m=cog_offset_m,
            added_weights=added_weights,
            initial_tilt_deg=initial_tilt_deg,
        )

    def set_payload(
        self,
        *,
        payload_mass_kg: float | None = None,
        cog_offset_m: Sequence[float] | None = None,
        added_weights: Sequence[Sequence[float]] | None = None,
        initial_tilt_deg: Sequence[float] | Keep | None = KEEP,
    ) -> None:
        """Change the payload while running: the table's pose and motion carry on.

        Raises:
            ValueError: from RigParams validation, naming the field.
            StaticsError: no CoG gives ``initial_tilt_deg``, or no equilibrium exists.
        """
        new = self.payload_params(
            payload_mass_kg=payload_mass_kg,
            cog_offset_m=cog_offset_m,
            added_weights=added_weights,
            initial_tilt_deg=initial_tilt_deg,
        )
        qpos, qvel = self.data.qpos.copy(), self.data.qvel.copy()
        self._configure(new)
        self._set_sliders(self._slider)
        self.data.qpos[:] = qpos
        self.data.qvel[:] = qvel
        mujoco.mj_forward(self.model, self.data)
        self._rest_cache = None

    # ----------------------------------------------------------------- stepping
    def step(self, dt_s: float) -> None:
        """Advance by dt_s: the units' loop at substeps <= physics_dt_s, MuJoCo below that."""
        h, n_sub = self._substeps(dt_s)
        p = self.params
        play = np.full(2, self.unit_backlash_mm * 1e-3)
        for _ in range(n_sub):
            start = self._slider
            self._u, self._v, self._slider = _units(
                self._u,
                self._v,
                self._slider,
                self._target,
                h,
                p.unit_speed_limit_mps,
                p.unit_accel_limit_mps2,
                play,
            )
            self._advance(start, h)
        self._finish(dt_s)

    def _substeps(self, dt_s: float) -> tuple[float, int]:
        """The units' substep h <= physics_dt_s and how many make dt_s."""
        if not (math.isfinite(dt_s) and dt_s > 0.0):
            raise ValueError(f"dt_s must be a positive finite number, got {dt_s}")
        n_sub = max(1, math.ceil(dt_s / self.params.physics_dt_s - 1e-9))
        return dt_s / n_sub, n_sub

    def _advance(self, slider_start_m: np.ndarray, h_s: float) -> None:
        """MuJoCo over one units' substep of h_s, the sliders going from slider_start_m to
        where the units have just put them.

        The accelerometer is read in the substep's last MuJoCo step (0.3 ms before the
        state reached), at the state and slider positions whose forces that step integrates.
        Read after the step instead, with the sliders where the units put them, it was off
        the table's own motion while a slider moved, by about 0.019 m/s^2 (0.11 deg) at full
        unit speed: the stiff legs turn the integrator's small lag behind the driven sliders
        into a leg force. Halving the step halved it, so it was the discretisation's, not
        the physics' (docs/rig.md "Two engines").
        """
        m, d, opt = self.model, self.data, self._opt
        if h_s not in self._substep_cache:
            n = mujoco_model.steps_per_substep(self.params, h_s)
            self._substep_cache[h_s] = (n, h_s / n)
        n_mj, opt.timestep = self._substep_cache[h_s]
        self._gust()
        # Tension only: a slack leg's damper is off (MuJoCo's would push).
        self._leg_damper[:] = self._leg_damping * (self._leg_length > self._leg_rest_m)
        opt.disableflags |= _SKIPPED_IN_STEPS
        try:
            end = self._slider
            if end[0] == slider_start_m[0] and end[1] == slider_start_m[1]:
                if n_mj > 1:
                    mujoco.mj_step(m, d, nstep=n_mj - 1)
                opt.disableflags &= ~_SENSORS
                mujoco.mj_step(m, d)
                return
            # The sliders move linearly over the substep: each MuJoCo step sees its midpoint.
            frac = (np.arange(n_mj) + 0.5) / n_mj
            path = slider_start_m + frac[:, None] * (end - slider_start_m)
            places = path[:, :, None] * self._slider_dirs  # (n_mj, 2, 3)
            site, body = self._site_view, self._body_view
            for k in range(n_mj):
                site[:] = places[k]
                if body is not None:
                    body[:] = places[k]
                if k == n_mj - 1:
                    opt.disableflags &= ~_SENSORS
                mujoco.mj_step(m, d)
            self._place_sliders(end[:, None] * self._slider_dirs)
        finally:
            opt.disableflags &= ~_SKIPPED_IN_STEPS

    def _finish(self, dt_s: float) -> None:
        self._time_s += dt_s
        # Outputs of the state reached, but the sensors as the last step read them.
        self._opt.disableflags |= _SENSORS
        try:
            mujoco.mj_forward(self.model, self.data)
        finally:
            self._opt.disableflags &= ~_SENSORS

    def _gust(self) -> None:
        """Random horizontal force on the load's centre of gravity, held over a substep."""
        std = self.params.wind_force_std_n
        if std <= 0.0:
            return
        d = self.data
        force = np.array([*self._rng.normal(0.0, std, 2), 0.0])
        lever = d.subtree_com[self._table] - d.xipos[self._table]
        d.xfrc_applied[self._table, :3] = force
        d.xfrc_applied[self._table, 3:] = np.cross(lever, force)

    # ----------------------------------------------------------------- outputs
    @property
    def unit_pos_m(self) -> np.ndarray:
        """Positions [unit_x, unit_y] in m (the motors' encoders, as the joint states)."""
        return self._u.copy()

    @property
    def slider_pos_m(self) -> np.ndarray:
        """Where the sliders are [unit_x, unit_y] in m: the motors' positions less the play."""
        return self._slider.copy()

    @property
    def unit_vel_m_s(self) -> np.ndarray:
        return self._v.copy()

    @property
    def target_pos_m(self) -> np.ndarray:
        return self._target.copy()

    @property
    def rotation_matrix(self) -> np.ndarray:
        """Body -> world rotation (3, 3)."""
        rot: np.ndarray = self.data.xmat[self._table].reshape(3, 3).copy()
        return rot

    @property
    def true_tilt_rad(self) -> np.ndarray:
        """Ground truth [theta_x, theta_y] in rad from the table's orientation."""
        return self._tilt_of_qpos(self.data.qpos)

    @property
    def rest_tilt_rad(self) -> np.ndarray:
        """Tilt the body settles to at the current slider positions (MuJoCo's statics)."""
        if self._rest_cache is None or not np.array_equal(self._rest_cache[0], self._slider):
            self._rest_cache = (self._slider.copy(), self.rest_pose_at(self._slider)[0])
        return self._rest_cache[1].copy()

    def rest_pose_at(self, slider_m: Sequence[float] | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rest tilt [theta_x, theta_y] (rad) and leg tensions [A, B, C, D] (N) at these
        slider positions, from MuJoCo's statics; the rig's state is not touched."""
        saved = (self.data.qpos.copy(), self.data.qvel.copy())
        try:
            qpos = self._continued_equilibrium(np.asarray(slider_m, float))
            self._generalised_force(qpos)  # tendon lengths at the rest pose
            return self._tilt_of_qpos(qpos), self.leg_tensions_n
        finally:
            self._set_sliders(self._slider)
            self.data.qpos[:], self.data.qvel[:] = saved
            mujoco.mj_forward(self.model, self.data)

    @property
    def orientation_xyzw(self) -> np.ndarray:
        """Body -> world orientation quaternion [x, y, z, w]."""
        w, x, y, z = self.data.xquat[self._table]
        return np.array([x, y, z, w])

    @property
    def angular_velocity_rad_s(self) -> np.ndarray:
        """Angular velocity in the body frame (3,)."""
        omega: np.ndarray = self.data.qvel[_ROT].copy()
        return omega

    @property
    def specific_force_m_s2(self) -> np.ndarray:
        """MuJoCo's accelerometer at the mount: specific force a - g in the body frame, as
        the last MuJoCo step read it (`_advance`)."""
        f: np.ndarray = self.data.sensordata[self._accel : self._accel + 3].copy()
        return f

    @property
    def leg_tensions_n(self) -> np.ndarray:
        """Leg tensions [A, B, C, D] in N now (0 = slack), from the tendons' stretch."""
        return self._tensions_n(self.data)

    def _tensions_n(self, data: mujoco.MjData) -> np.ndarray:
        stretch = data.ten_length[self._legs] - self._leg_rest_m
        tension: np.ndarray = self.params.leg_stiffness_n_per_m * np.maximum(stretch, 0.0)
        return tension

    def scene(self) -> RigScene:
        """Where the parts are now: MuJoCo's kinematics of the current joint positions.

        Computed on a scratch MjData, so the stepping data (and what the next step does) is
        not touched; the stepping data's own kinematics are those of the step's start.
        """
        m, d, p = self.model, self._scene_data, self.params
        d.qpos[:] = self.data.qpos
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_tendon(m, d)
        w, x, y, z = d.xquat[self._table]
        return RigScene(
            origin_m=d.xpos[self._table],
            orientation_xyzw=np.array([x, y, z, w]),
            rotation=d.xmat[self._table].reshape(3, 3),
            hook_m=d.site_xpos[self._hook_site],
            trolley_m=d.xpos[self._rope],  # the rope's hinges
            corners_m=d.site_xpos[self._corner_sites],
            leg_tensions_n=self._tensions_n(d),
            sliders_m=d.site_xpos[self._slider_sites],
            cog_m=d.subtree_com[self._table],
            weights_m=d.xpos[self._weight_bodies].reshape(-1, 3),
            half_size_m=np.array([p.half_length_m, p.half_width_m]),
            payload_cog_body_m=np.array(self.cog_offset_m),
            true_tilt_rad=self._tilt_of_qpos(d.qpos),
            load_weight_n=total_mass_kg(p) * p.gravity_m_s2,
        )

    @property
    def added_weights(self) -> tuple[Weight, ...]:
        return self.params.added_weights


class MujocoBatch:
    """N MuJoCo rigs, one MjData each, behind the part of `RigBatch` that episodes use.

    MuJoCo steps one model per call, so the rigs step one after the other; what batching
    buys here is that the sensors and the policies around them run as arrays. A row's
    numbers are those of the same rig alone, exactly.
    """

    engine = "mujoco"

    def __init__(
        self,
        params: Sequence[RigParams],
        seeds: Sequence[int],
        unit_backlash_mm: Sequence[float] | None = None,
    ) -> None:
        play = [0.0] * len(params) if unit_backlash_mm is None else list(unit_backlash_mm)
        if not (len(params) == len(seeds) == len(play)) or not params:
            raise ValueError(
                f"need one seed and backlash per rig, got {len(params)} rigs, "
                f"{len(seeds)} seeds, {len(play)} backlash values"
            )
        if len({p.physics_dt_s for p in params}) != 1:
            raise ValueError("all rigs of a batch must share physics_dt_s")
        built: dict[RigParams, MujocoRig] = {}  # rows of equal params share one solve
        self.rigs = []
        for p, seed, b in zip(params, seeds, play, strict=True):
            first = built.get(p)
            self.rigs.append(MujocoRig(p, seed, b) if first is None else first.replica(seed, b))
            built.setdefault(p, self.rigs[-1])
        self._vmax = np.array([[p.unit_speed_limit_mps] * 2 for p in params])
        self._amax = np.array([[p.unit_accel_limit_mps2] * 2 for p in params])
        self._play = np.array([[r.unit_backlash_mm * 1e-3] * 2 for r in self.rigs])

    @property
    def n(self) -> int:
        return len(self.rigs)

    @property
    def time_s(self) -> float:
        return self.rigs[0].time_s

    def step(self, dt_s: float) -> None:
        """Every rig by dt_s: the units' loops of all rigs as one array step per substep."""
        h, n_sub = self.rigs[0]._substeps(dt_s)
        rigs = self.rigs
        u = np.array([r._u for r in rigs])
        v = np.array([r._v for r in rigs])
        slider = np.array([r._slider for r in rigs])
        target = np.array([r._target for r in rigs])
        for _ in range(n_sub):
            start = slider
            u, v, slider = _units(u, v, slider, target, h, self._vmax, self._amax, self._play)
            for i, r in enumerate(rigs):
                r._u, r._v, r._slider = u[i], v[i], slider[i]
                r._advance(start[i], h)
        for r in rigs:
            r._finish(dt_s)

    def command(self, target_m: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """Set absolute targets (N, 2) in m (or for ``rows`` only); returns them clamped."""
        index = range(self.n) if rows is None else rows
        return np.array([self.rigs[i].command(t) for i, t in zip(index, target_m, strict=True)])

    @property
    def u(self) -> np.ndarray:
        """Motor (encoder) positions (N, 2) in m."""
        return np.array([rig.unit_pos_m for rig in self.rigs])

    @property
    def specific_force_m_s2(self) -> np.ndarray:
        return np.array([rig.specific_force_m_s2 for rig in self.rigs])

    @property
    def true_tilt_rad(self) -> np.ndarray:
        return np.array([rig.true_tilt_rad for rig in self.rigs])
