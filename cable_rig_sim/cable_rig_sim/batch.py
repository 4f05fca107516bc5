"""N independent simulated rigs stepped at once as arrays: the one implementation of the plant.

Each row is a rig with its own parameters (payload, geometry, actuators, gusts) and its own
random stream. `CableRig` (physics.py), which the ROS node and the lockstep runner use, is
this class with N = 1, so a result of one path holds for the other.

Statics without tables: the rest pose is tracked by Newton from the previous physics step's
equilibrium (statics.track_row), which costs one or two Newton iterations per step and
is the exact energy minimum to about 1e-10 rad, where a per-payload table took 0.15 s to
build and was off by up to 0.02 deg along the slack-leg kinks.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit

from cable_rig_sim.actuators import check_backlash_mm, unit_step, unit_step_one
from cable_rig_sim.dynamics import BodyModel, build_body_models, continuous, discretise
from cable_rig_sim.params import RigParams
from cable_rig_sim.statics import (
    SETTLED_STEP_M,
    Bridle,
    cog_row,
    lengths_row,
    resolve_cog_offsets,
    rotation_vector_one,
    solve_bridle,
    track_row,
)

__all__ = ["RigBatch", "compile_kernels"]

_Q = np.array([[0.0, -1.0], [1.0, 0.0]])
_WIND_BLOCK = 256  # gust draws are made per row in blocks, consumed one physics step at a time


class RigBatch:
    """N cable rigs, each starting at rest in its static equilibrium with both units at 0.

    Args:
        params: one RigParams per rig; all must share ``physics_dt_s``.
        seeds: one seed per rig (its gust stream depends on nothing else).
        cog_offsets_m: payload CoGs (N, 3) to use as they are; None resolves them from
            the params (``initial_tilt_deg``), all rows at once.
        unit_backlash_mm: play of the units' lead screws per rig, mm (None: none). Off by
            default; not a RigParams field (the statics do not see it): the node has its
            own `unit_backlash_mm` parameter.

    Raises:
        ValueError: lengths differ or the physics steps differ.
        StaticsError: a CoG for ``initial_tilt_deg`` or a statics solve does not converge.
    """

    def __init__(
        self,
        params: Sequence[RigParams],
        seeds: Sequence[int],
        cog_offsets_m: np.ndarray | None = None,
        unit_backlash_mm: Sequence[float] | None = None,
    ) -> None:
        if len(params) != len(seeds) or not params:
            raise ValueError(f"need one seed per rig, got {len(params)} rigs, {len(seeds)} seeds")
        if len({p.physics_dt_s for p in params}) != 1:
            raise ValueError("all rigs of a batch must share physics_dt_s")
        self.params = list(params)
        self.seeds = [int(s) for s in seeds]
        cogs = resolve_cog_offsets(params) if cog_offsets_m is None else cog_offsets_m
        self.cog_offsets_m = np.array(cogs, dtype=float).reshape(-1, 3)
        self.bridle = Bridle.of(params, self.cog_offsets_m)
        self.model: BodyModel = build_body_models(params, self.cog_offsets_m, self.bridle)
        self.physics_dt_s = params[0].physics_dt_s
        col = np.array  # per-row parameter columns
        self._vmax = col([[p.unit_speed_limit_mps] * 2 for p in params])
        self._amax = col([[p.unit_accel_limit_mps2] * 2 for p in params])
        self._stroke = col([[p.unit_stroke_m] * 2 for p in params])
        play_mm = check_backlash_mm(
            [0.0] * len(params) if unit_backlash_mm is None else unit_backlash_mm
        )
        if play_mm.shape != (len(params),):
            raise ValueError(f"need one unit_backlash_mm per rig, got {play_mm.shape}")
        self.unit_backlash_mm = play_mm
        self._play = np.repeat(play_mm[:, None] * 1e-3, 2, axis=1)
        self._has_play = bool(np.any(self._play > 0.0))
        self._wind = col([p.wind_force_std_n for p in params])
        self._windy = np.flatnonzero(self._wind > 0.0)
        self._gravity = col([p.gravity_m_s2 for p in params])
        self._mount_from_cog = -self.bridle.cog_at_zero_m  # mount at the body origin
        self._diagonals = np.stack([self.bridle.e2, self.bridle.e1], axis=1)  # theta_x, theta_y
        a, b_w, b_f = continuous(self.model)
        # q'' = accel @ [x, w] (+ accel_f @ force): one product per evaluation.
        self._accel = np.concatenate([a[:, 4:], b_w[:, 4:]], axis=2)
        self._accel_f = b_f[:, 4:]
        self._disc: dict[float, np.ndarray] = {}
        self._rest_hook = solve_bridle(self.bridle, np.zeros((len(params), 2))).hook_m
        self.reset()

    @property
    def n(self) -> int:
        return len(self.params)

    def _discretisation(self, h_s: float) -> np.ndarray:
        """[phi, gamma_w, gamma_dw, gamma_f] (N, 8, 14) for substeps of h_s."""
        key = round(h_s, 12)
        if key not in self._disc:
            d = discretise(self.model, h_s)
            self._disc[key] = np.concatenate([d.phi, d.gamma_w, d.gamma_dw, d.gamma_f], axis=2)
        return self._disc[key]

    # ----------------------------------------------------------------- commands
    def reset(self) -> None:
        """Back to t = 0, units at 0 and at rest, bodies at rest in the static equilibrium."""
        n = self.n
        self.time_s = 0.0
        self._rngs = [np.random.default_rng(s) for s in self.seeds]
        self._wind_draws = np.zeros((n, _WIND_BLOCK, 2))
        self._wind_next = _WIND_BLOCK
        self.u = np.zeros((n, 2))  # motor (encoder) positions, what the joint states report
        self.v = np.zeros((n, 2))
        self.target = np.zeros((n, 2))
        self.slider = np.zeros((n, 2))  # where the sliders (and cables) are
        self._hook = self._rest_hook.copy()
        self._settled = np.ones(n, dtype=bool)
        self.w = self._rest_rotation(self.slider, self._hook)
        self.x = np.zeros((n, 8))
        self.x[:, 2:4] = self.w
        self.force_n = np.zeros((n, 2))
        self._cache: dict[str, np.ndarray] = {}

    def command(self, target_m: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """Set absolute targets (N, 2) in m (or for ``rows`` only); returns them clamped.

        The caller validates (finite values); beyond-stroke targets are clamped.
        """
        sel = slice(None) if rows is None else rows
        accepted: np.ndarray = np.clip(target_m, -self._stroke[sel], self._stroke[sel])
        self.target[sel] = accepted
        return accepted

    def kick(self, cog_velocity_m_s: np.ndarray, angular_velocity_rad_s: np.ndarray) -> None:
        """Add impulses: horizontal CoG velocities (N, 2) and rotation rates (N, 2)."""
        self.x[:, 4:6] += cog_velocity_m_s
        self.x[:, 6:8] += angular_velocity_rad_s
        self._cache = {}

    def _rest_rotation(self, slider_m: np.ndarray, hook_m: np.ndarray) -> np.ndarray:
        """Rest rotations (N, 2) with the sliders at slider_m (N, 2) and the hooks at hook_m."""
        b = self.bridle
        w = np.empty((self.n, 2))
        _rest_rotations(b.cog_at_zero_m, b.slider_share, b.e1, b.e2, slider_m, hook_m, w)
        return w

    # ----------------------------------------------------------------- stepping
    def step(self, dt_s: float) -> None:
        """Advance every rig by dt_s in equal substeps no longer than ``physics_dt_s``."""
        n_sub = max(1, math.ceil(dt_s / self.physics_dt_s - 1e-9))
        h = dt_s / n_sub
        transition = self._discretisation(h)
        b = self.bridle
        u, v, slider = self.u.copy(), self.v.copy(), self.slider.copy()
        hook, settled, w, x = self._hook.copy(), self._settled.copy(), self.w, self.x
        force = np.zeros((self.n, 2))
        unresolved = np.empty(self.n, dtype=bool)
        for _ in range(n_sub):
            w_next = np.empty_like(w)
            _move_and_track(
                u, v, self.target, slider, self._vmax, self._amax, self._stroke, self._play,
                self._has_play, h, b.corners_m, b.stiffness_n_per_m, b.weight_n,
                b.rest_length_m, b.cog_at_zero_m, b.slider_share, b.e1, b.e2, hook, settled,
                w, w_next, unresolved,
            )  # fmt: skip
            if unresolved.any():  # a row still switching legs after its iterations
                rows = np.flatnonzero(unresolved)
                solved = solve_bridle(b.take(rows), slider[rows]).hook_m
                settled[rows] = np.max(np.abs(solved - hook[rows]), axis=1) < SETTLED_STEP_M
                hook[rows] = solved
                w_next[rows] = self._rest_rotation(slider, hook)[rows]
            if len(self._windy):
                force = self._gust()
            x_next = np.empty_like(x)
            _advance(transition, x, w, w_next, force, x_next)
            x, w = x_next, w_next
        self.u, self.v, self.slider, self._hook, self._settled = u, v, slider, hook, settled
        self.x, self.w = x, w
        self.force_n = force.copy()
        self.time_s += dt_s
        self._cache = {}

    def _gust(self) -> np.ndarray:
        if self._wind_next == _WIND_BLOCK:
            for i in self._windy:
                self._wind_draws[i] = self._rngs[i].normal(0.0, 1.0, (_WIND_BLOCK, 2))
            self._wind_next = 0
        force = self._wind[:, None] * self._wind_draws[:, self._wind_next]
        self._wind_next += 1
        return force

    # ----------------------------------------------------------------- outputs
    @property
    def rotation_matrix(self) -> np.ndarray:
        """Body -> world rotations (N, 3, 3)."""
        return self._outputs()["rot"]

    def _outputs(self) -> dict[str, np.ndarray]:
        """Rotations, body rates, q'' and specific forces of the current state, computed
        together once per step (one kernel call)."""
        if "rot" not in self._cache:
            n = self.n
            out = {"rot": np.empty((n, 3, 3)), "omega": np.empty((n, 3)), "qdd": np.empty((n, 4))}
            out["sf"], out["tilt"] = np.empty((n, 3)), np.empty((n, 2))
            _body_outputs(
                self.x, self.w, self.force_n, self._accel, self._accel_f, len(self._windy) > 0,
                self._gravity, self._mount_from_cog, self._diagonals, out["rot"], out["omega"],
                out["qdd"], out["sf"], out["tilt"],
            )  # fmt: skip
            self._cache.update(out)
        return self._cache

    @property
    def true_tilt_rad(self) -> np.ndarray:
        """Ground truth [theta_x, theta_y] (N, 2) in rad: asin of each diagonal's rise."""
        return self._outputs()["tilt"]

    @property
    def rest_tilt_rad(self) -> np.ndarray:
        """Tilt (N, 2) the bodies settle to at the current slider positions."""
        return self._tilt_of(rotation_matrices(self.w[:, 0], self.w[:, 1])[:, 2])

    def _tilt_of(self, up: np.ndarray) -> np.ndarray:
        """[theta_x, theta_y] (N, 2) of world-up vectors (N, 3) in the body frames."""
        tilt = np.empty((self.n, 2))
        _tilts(self._diagonals, np.ascontiguousarray(up, dtype=float), tilt)
        return tilt

    @property
    def orientation_xyzw(self) -> np.ndarray:
        """Body -> world orientation quaternions (N, 4) [x, y, z, w] (yaw held at 0)."""
        rx, ry = self.x[:, 2], self.x[:, 3]
        angle = np.hypot(rx, ry)
        small = angle < 1e-12
        if small.any():
            s = np.where(small, 0.5, np.sin(0.5 * angle) / np.where(small, 1.0, angle))
        else:  # the same values in fewer operations (a node takes one row per step)
            s = np.sin(0.5 * angle) / angle
        q = np.zeros((self.n, 4))
        q[:, 0], q[:, 1], q[:, 3] = rx * s, ry * s, np.cos(0.5 * angle)
        return q

    @property
    def angular_velocity_rad_s(self) -> np.ndarray:
        """Angular velocities (N, 3) in the body frame (rotation vector's right Jacobian)."""
        return self._outputs()["omega"]

    @property
    def acceleration_q(self) -> np.ndarray:
        """Second derivatives (N, 4) of q = [s_x, s_y, r_x, r_y]."""
        return self._outputs()["qdd"]

    @property
    def specific_force_m_s2(self) -> np.ndarray:
        """Specific force a - g (N, 3) at the inclinometer mounts (top-surface centre), body."""
        return self._outputs()["sf"]

    @property
    def mechanical_energy_j(self) -> np.ndarray:
        """Kinetic plus potential energy (N,) of each load relative to its current rest pose."""
        q, qd = self.x[:, :4].copy(), self.x[:, 4:]
        q[:, 2:] -= self.w
        m = self.model
        kin = np.einsum("ni,nij,nj->n", qd, m.mass_matrix, qd)
        pot = np.einsum("ni,nij,nj->n", q, m.stiffness, q)
        energy: np.ndarray = 0.5 * (kin + pot)
        return energy

    @property
    def rest_hook_m(self) -> np.ndarray:
        """Hook positions (N, 3) in the body frame at the tracked rest pose (the statics')."""
        return self._hook

    # ----------------------------------------------------------------- payload change
    @property
    def hook_xy_m(self) -> np.ndarray:
        """Horizontal hook positions (N, 2) in the world, from the body state."""
        ell = self.model.hook_above_cog_m[:, None]
        hook: np.ndarray = self.x[:, 0:2] - ell * ((self.x[:, 2:4] - self.w) @ _Q.T)
        return hook

    def hook_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Horizontal hook positions (N, 2) and velocities from the body state."""
        ell = self.model.hook_above_cog_m[:, None]
        hook = self.hook_xy_m
        w_rate = self.rest_rotation_rate()
        rate = self.x[:, 4:6] - ell * ((self.x[:, 6:8] - w_rate) @ _Q.T)
        return hook, rate

    def rest_rotation_rate(self) -> np.ndarray:
        """d/dt of the rest rotation (N, 2) at the current slider velocities."""
        eps = 1e-4  # s; finite difference along the slider velocities
        moving = self.v
        if self._has_play:  # a slider moves only while the screw pushes it across the gap
            gap = self.u - self.slider
            pushed = (np.abs(gap) >= 0.5 * self._play - 1e-15) & (gap * self.v > 0.0)
            moving = np.where(pushed | (self._play == 0.0), self.v, 0.0)
        ahead = self.slider + moving * eps
        hook = solve_bridle(self.bridle, ahead, self._hook).hook_m
        rate: np.ndarray = (self._rest_rotation(ahead, hook) - self.w) / eps
        return rate

    def adopt(self, old: RigBatch, rows: Sequence[int] | None = None) -> None:
        """Carry on from ``old`` (same rows, a new payload): units, time, streams, motion.

        The hook's position and velocity and the bodies' orientation and rates are kept, so
        a new centre of gravity leaves a body out of its new equilibrium and it swings there.
        Only ``rows`` (None: all) changed payload; the others carry on exactly as they were.
        """
        hook, hook_rate = old.hook_state()
        self.time_s = old.time_s
        self._rngs, self._wind_draws, self._wind_next = old._rngs, old._wind_draws, old._wind_next
        self.u, self.v, self.target = old.u.copy(), old.v.copy(), old.target.copy()
        self.slider = old.slider.copy()
        self._hook = solve_bridle(self.bridle, self.slider).hook_m
        self._settled = np.ones(self.n, dtype=bool)
        self.w = self._rest_rotation(self.slider, self._hook)
        w_rate = self.rest_rotation_rate()
        ell = self.model.hook_above_cog_m[:, None]
        x = old.x.copy()
        x[:, 0:2] = hook + ell * ((x[:, 2:4] - self.w) @ _Q.T)
        x[:, 4:6] = hook_rate + ell * ((x[:, 6:8] - w_rate) @ _Q.T)
        self.x = x
        self.force_n = old.force_n.copy()
        self._cache = {}
        if rows is not None:
            keep = np.ones(self.n, dtype=bool)
            keep[list(rows)] = False
            self.x[keep], self.w[keep], self._hook[keep] = old.x[keep], old.w[keep], old._hook[keep]
            self._settled[keep] = old._settled[keep]


@njit(cache=True, error_model="numpy")
def rotation_coefficients_one(a: float, b: float) -> tuple[float, float, float]:
    """sin(t)/t, (1-cos t)/t^2, (t-sin t)/t^3 for the rotation vector (a, b, 0), t = |.|."""
    t2 = a * a + b * b
    if t2 < 1e-8:  # series: the closed forms lose all digits near 0
        return 1.0 - t2 / 6.0, 0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0
    t = math.sqrt(t2)
    sin_t = math.sin(t)
    return sin_t / t, (1.0 - math.cos(t)) / t2, (t - sin_t) / (t2 * t)


@njit(cache=True, error_model="numpy")
def rotation_matrix_one(a: float, b: float, s: float, c1: float, r: np.ndarray) -> None:
    """Rodrigues' formula (3, 3) into r for the yaw-free rotation vector (a, b, 0); s, c1
    are the first two of `rotation_coefficients_one`."""
    r[0, 0] = 1.0 - c1 * b * b
    r[0, 1] = r[1, 0] = c1 * a * b
    r[0, 2] = s * b
    r[1, 1] = 1.0 - c1 * a * a
    r[1, 2] = -s * a
    r[2, 0] = -s * b
    r[2, 1] = s * a
    r[2, 2] = 1.0 - c1 * (a * a + b * b)


@njit(cache=True, error_model="numpy")
def _rotation_matrices(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    for n in range(a.shape[0]):
        s, c1, _ = rotation_coefficients_one(a[n], b[n])
        rotation_matrix_one(a[n], b[n], s, c1, out[n])


def rotation_matrices(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rodrigues' formula (N, 3, 3) for yaw-free rotation vectors (a, b, 0)."""
    a, b = (np.ascontiguousarray(v, dtype=float).reshape(-1) for v in (a, b))
    r = np.empty((len(a), 3, 3))
    _rotation_matrices(a, b, r)
    return r


@njit(cache=True, error_model="numpy")
def _body_outputs(
    x: np.ndarray,
    w: np.ndarray,
    force: np.ndarray,
    accel: np.ndarray,
    accel_f: np.ndarray,
    windy: bool,
    gravity: np.ndarray,
    mount: np.ndarray,
    diagonals: np.ndarray,
    rot: np.ndarray,
    omega: np.ndarray,
    qdd: np.ndarray,
    sf: np.ndarray,
    tilt: np.ndarray,
) -> None:
    """Per row: the rotation R (3, 3), the body rates J_r(phi) phi' (3,), q'' (4,), the
    specific force at the mount (3,), body frame, and the true tilt (2,) (`tilt_one`).

    f = R^T (s'' + alpha x c + omega x (omega x c) + g z) with c = R m (G -> mount) and
    alpha = (r_x'', r_y'', 0), taken into the body frame: R^T (alpha x R m) =
    (R^T alpha) x m and R^T (omega x (omega x R m)) = w (w . m) - m |w|^2, w = R^T omega.
    """
    state = np.empty(10)
    for n in range(x.shape[0]):
        a, b, ad, bd = x[n, 2], x[n, 3], x[n, 6], x[n, 7]
        s, c1, c2 = rotation_coefficients_one(a, b)
        r = rot[n]
        rotation_matrix_one(a, b, s, c1, r)
        om = omega[n]
        om[0] = ad + c2 * (-b * b * ad + a * b * bd)
        om[1] = bd + c2 * (a * b * ad - a * a * bd)
        om[2] = -c1 * (a * bd - b * ad)
        state[:8] = x[n]
        state[8], state[9] = w[n, 0], w[n, 1]
        for i in range(4):
            acc = 0.0
            for j in range(10):
                acc += accel[n, i, j] * state[j]
            if windy:
                acc += accel_f[n, i, 0] * force[n, 0] + accel_f[n, i, 1] * force[n, 1]
            qdd[n, i] = acc
        m = mount[n]
        # Into the body frame: lin = R^T (s'' + g z), ang = R^T alpha.
        lin0 = r[0, 0] * qdd[n, 0] + r[1, 0] * qdd[n, 1] + r[2, 0] * gravity[n]
        lin1 = r[0, 1] * qdd[n, 0] + r[1, 1] * qdd[n, 1] + r[2, 1] * gravity[n]
        lin2 = r[0, 2] * qdd[n, 0] + r[1, 2] * qdd[n, 1] + r[2, 2] * gravity[n]
        ang0 = r[0, 0] * qdd[n, 2] + r[1, 0] * qdd[n, 3]
        ang1 = r[0, 1] * qdd[n, 2] + r[1, 1] * qdd[n, 3]
        ang2 = r[0, 2] * qdd[n, 2] + r[1, 2] * qdd[n, 3]
        wm = om[0] * m[0] + om[1] * m[1] + om[2] * m[2]
        ww = om[0] * om[0] + om[1] * om[1] + om[2] * om[2]
        sf[n, 0] = lin0 + (ang1 * m[2] - ang2 * m[1]) + (om[0] * wm - m[0] * ww)
        sf[n, 1] = lin1 + (ang2 * m[0] - ang0 * m[2]) + (om[1] * wm - m[1] * ww)
        sf[n, 2] = lin2 + (ang0 * m[1] - ang1 * m[0]) + (om[2] * wm - m[2] * ww)
        tilt_one(diagonals[n], r[2], tilt[n])


@njit(cache=True, error_model="numpy")
def tilt_one(diagonals: np.ndarray, up: np.ndarray, tilt: np.ndarray) -> None:
    """[theta_x, theta_y] (2,) in rad of the world-up vector ``up`` (3,) in the body frame:
    asin of each diagonal's rise (diagonals (2, 3): the ones theta_x and theta_y tilt)."""
    for k in range(2):
        tilt[k] = math.asin(
            diagonals[k, 0] * up[0] + diagonals[k, 1] * up[1] + diagonals[k, 2] * up[2]
        )


@njit(cache=True, error_model="numpy")
def _tilts(diagonals: np.ndarray, up: np.ndarray, tilt: np.ndarray) -> None:
    """`tilt_one` of every row."""
    for n in range(up.shape[0]):
        tilt_one(diagonals[n], up[n], tilt[n])


# The substep as compiled kernels, one row at a time (numba, cached on disk like the statics'):
# as array operations their per-call overhead was most of an episode's time at N = 1.


@njit(cache=True, error_model="numpy")
def _rest_rotation_one(hook: np.ndarray, g: np.ndarray) -> tuple[float, float]:
    """Rest rotation of one row with the hook at ``hook`` and the CoG at g: G hangs below."""
    q0, q1, q2 = hook[0] - g[0], hook[1] - g[1], hook[2] - g[2]
    norm = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2)
    return rotation_vector_one(q0 / norm, q1 / norm, q2 / norm)


@njit(cache=True, error_model="numpy")
def _rest_rotations(
    cog0: np.ndarray,
    share: np.ndarray,
    e1: np.ndarray,
    e2: np.ndarray,
    slider: np.ndarray,
    hook: np.ndarray,
    out: np.ndarray,
) -> None:
    g = np.empty(3)
    for n in range(hook.shape[0]):
        cog_row(cog0[n], share[n], e1[n], e2[n], slider[n], g)
        out[n, 0], out[n, 1] = _rest_rotation_one(hook[n], g)


@njit(cache=True, error_model="numpy")
def _move_and_track(
    u: np.ndarray,
    v: np.ndarray,
    target: np.ndarray,
    slider: np.ndarray,
    vmax: np.ndarray,
    amax: np.ndarray,
    stroke: np.ndarray,
    play: np.ndarray,
    has_play: bool,
    h_s: float,
    corners: np.ndarray,
    k: np.ndarray,
    weight: np.ndarray,
    rest_length: np.ndarray,
    cog0: np.ndarray,
    share: np.ndarray,
    e1: np.ndarray,
    e2: np.ndarray,
    hook: np.ndarray,
    settled: np.ndarray,
    w: np.ndarray,
    w_next: np.ndarray,
    unresolved: np.ndarray,
) -> None:
    """One substep of the units (profile, stroke, play) and of the rest pose, in place:
    a row whose sliders moved or whose equilibrium has not settled takes one tracking
    iteration (statics.track_row); ``unresolved`` marks rows left for the damped solve."""
    lengths, g, scratch = np.empty(4), np.empty(3), np.empty((5, 4))
    for n in range(u.shape[0]):
        moved = False
        for j in range(2):
            if u[n, j] != target[n, j] or v[n, j] != 0.0:  # idle units stay exactly put
                pos, vel = unit_step_one(
                    u[n, j], v[n, j], target[n, j], h_s, vmax[n, j], amax[n, j]
                )
                # Hard stop at the stroke ends (the profile never reaches it for clamped targets).
                u[n, j], v[n, j] = min(max(pos, -stroke[n, j]), stroke[n, j]), vel
            # The play of the lead screw: the slider moves only when the screw pushes it.
            half = 0.5 * play[n, j]
            s = min(max(slider[n, j], u[n, j] - half), u[n, j] + half) if has_play else u[n, j]
            moved |= s != slider[n, j]
            slider[n, j] = s
        unresolved[n] = False
        if not moved and settled[n]:
            w_next[n] = w[n]
            continue
        lengths_row(rest_length[n], slider[n], lengths)
        cog_row(cog0[n], share[n], e1[n], e2[n], slider[n], g)
        before0, before1, before2 = hook[n, 0], hook[n, 1], hook[n, 2]
        if track_row(corners[n], k[n], weight[n], lengths, g, hook[n], scratch):
            hook[n, 0], hook[n, 1], hook[n, 2] = before0, before1, before2
            unresolved[n] = True
            continue
        step = max(abs(hook[n, 0] - before0), abs(hook[n, 1] - before1), abs(hook[n, 2] - before2))
        settled[n] = step < SETTLED_STEP_M
        w_next[n, 0], w_next[n, 1] = _rest_rotation_one(hook[n], g)


@njit(cache=True, error_model="numpy")
def _advance(
    transition: np.ndarray,
    x: np.ndarray,
    w: np.ndarray,
    w_next: np.ndarray,
    force: np.ndarray,
    x_next: np.ndarray,
) -> None:
    """x_next = transition @ [x, w, w_next - w, force] row by row (the exact discretisation
    with first-order hold on the rest rotation and zero-order hold on the gust)."""
    state = np.empty(14)
    for n in range(x.shape[0]):
        state[:8] = x[n]
        state[8], state[9] = w[n, 0], w[n, 1]
        state[10], state[11] = w_next[n, 0] - w[n, 0], w_next[n, 1] - w[n, 1]
        state[12], state[13] = force[n, 0], force[n, 1]
        for i in range(8):
            acc = 0.0
            for j in range(14):
                acc += transition[n, i, j] * state[j]
            x_next[n, i] = acc


def compile_kernels() -> None:
    """Compile every kernel of the plant, or load it from numba's disk cache: a default rig
    built, commanded, stepped and read, and the actuator law on arrays (the MuJoCo engine's
    use). `make venv` runs it, so that no node compiles when it starts, and the rig node
    before rclpy starts, so that loading them does not delay a stop (NodeSpec.prepare)."""
    rig = RigBatch([RigParams(), RigParams(wind_force_std_n=1.0, slider_mass_kg=2.0)], [0, 1],
                   unit_backlash_mm=[0.0, 0.5])  # fmt: skip
    rig.command(np.array([[0.01, -0.02], [0.0, 0.01]]))
    for _ in range(3):
        rig.step(0.01)
        _ = rig.specific_force_m_s2, rig.true_tilt_rad, rig.angular_velocity_rad_s
    _ = rig.rest_tilt_rad
    unit_step(np.zeros(2), np.zeros(2), np.ones(2), 0.01, 0.01, 0.1)
