"""N independent simulated rigs stepped at once as arrays: the one implementation of the plant.

Each row is a rig with its own parameters (payload, geometry, actuators, gusts) and its own
random stream. `CableRig` (physics.py), which the ROS node and the lockstep runner use, is
this class with N = 1, so a result of one path holds for the other.

Statics without tables: the rest pose is tracked by Newton from the previous physics step's
equilibrium (statics.track_bridle), which costs one or two Newton iterations per step and
is the exact energy minimum to about 1e-10 rad, where a per-payload table took 0.15 s to
build and was off by up to 0.02 deg along the slack-leg kinks.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from cable_rig_sim.actuators import backlash, check_backlash_mm, unit_step
from cable_rig_sim.dynamics import BodyModel, build_body_models, continuous, discretise
from cable_rig_sim.params import RigParams
from cable_rig_sim.statics import (
    SETTLED_STEP_M,
    Bridle,
    resolve_cog_offsets,
    rotation_vector_from_up,
    solve_bridle,
    track_bridle,
)

__all__ = ["RigBatch"]

_Q = np.array([[0.0, -1.0], [1.0, 0.0]])
_LEVI_CIVITA = np.zeros((3, 3, 3))  # (u x v)_i = eps_ijk u_j v_k
_LEVI_CIVITA[0, 1, 2] = _LEVI_CIVITA[1, 2, 0] = _LEVI_CIVITA[2, 0, 1] = 1.0
_LEVI_CIVITA[0, 2, 1] = _LEVI_CIVITA[2, 1, 0] = _LEVI_CIVITA[1, 0, 2] = -1.0
# (a, b) of the rotation vectors and their _rotation_coefficients.
_Coefficients = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]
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
        self._all_settled = True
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
        g = self.bridle.cog_m(slider_m)
        up = hook_m - g
        return rotation_vector_from_up(up / np.sqrt(np.sum(up * up, axis=1))[:, None])

    # ----------------------------------------------------------------- stepping
    def step(self, dt_s: float) -> None:
        """Advance every rig by dt_s in equal substeps no longer than ``physics_dt_s``."""
        n_sub = max(1, math.ceil(dt_s / self.physics_dt_s - 1e-9))
        h = dt_s / n_sub
        transition = self._discretisation(h)
        u, v, w = self.u, self.v, self.w
        slider, target = self.slider, self.target
        # The state and its inputs side by side: [x, w, w_next - w, gust force] (N, 14).
        state = np.zeros((self.n, 14))
        state[:, :8] = self.x
        for _ in range(n_sub):
            if (u != target).any() or v.any():  # idle units stay exactly put
                u, v = unit_step(u, v, target, h, self._vmax, self._amax)
                # Hard stop at the stroke ends (the profile never reaches it for clamped targets).
                u = np.minimum(np.maximum(u, -self._stroke), self._stroke)
            new_slider = backlash(slider, u, self._play) if self._has_play else u
            w_next = self._track(slider, new_slider, w)
            slider = new_slider
            state[:, 8:10] = w
            state[:, 10:12] = w_next - w
            if len(self._windy):
                state[:, 12:] = self._gust()
            state[:, :8] = np.einsum("nij,nj->ni", transition, state)
            w = w_next
        x = state[:, :8].copy()
        inputs = state[:, 8:]
        self.u, self.v, self.x, self.w = u, v, x, w
        self.slider = slider
        self.force_n = inputs[:, 4:].copy()
        self.time_s += dt_s
        self._cache = {}

    def _track(self, old_slider: np.ndarray, slider: np.ndarray, w: np.ndarray) -> np.ndarray:
        """Rest rotations (N, 2) at the new slider positions: one Newton iteration per row
        whose slider moved or whose equilibrium has not settled yet; the rest keep theirs."""
        moved = slider != old_slider
        if self._all_settled and not moved.any():
            return w
        todo = np.any(moved, axis=1) | ~self._settled
        rows = None if todo.all() else np.flatnonzero(todo)
        self._hook, step_m = track_bridle(self.bridle, slider, self._hook, rows)
        self._settled = np.where(todo, step_m < SETTLED_STEP_M, self._settled)
        self._all_settled = bool(self._settled.all())
        return self._rest_rotation(slider, self._hook)

    def _gust(self) -> np.ndarray:
        if self._wind_next == _WIND_BLOCK:
            for i in self._windy:
                self._wind_draws[i] = self._rngs[i].normal(0.0, 1.0, (_WIND_BLOCK, 2))
            self._wind_next = 0
        force = self._wind[:, None] * self._wind_draws[:, self._wind_next]
        self._wind_next += 1
        return force

    # ----------------------------------------------------------------- outputs
    def _cached(self, key: str, make: Callable[[], np.ndarray]) -> np.ndarray:
        """An output of the current state, computed once per step."""
        if key not in self._cache:
            self._cache[key] = make()
        return self._cache[key]

    @property
    def rotation_matrix(self) -> np.ndarray:
        """Body -> world rotations (N, 3, 3)."""
        return self._cached("rot", lambda: rotation_matrices(*self._coefficients))

    @property
    def _coefficients(self) -> _Coefficients:
        # The one entry of the output cache that is a tuple, not an array: it is reset with
        # the others, which a separate attribute would have to repeat at every reset.
        if "coef" not in self._cache:
            a, b = self.x[:, 2], self.x[:, 3]
            self._cache["coef"] = (a, b, *_rotation_coefficients(a, b))  # type: ignore[assignment]
        return self._cache["coef"]  # type: ignore[return-value]

    @property
    def true_tilt_rad(self) -> np.ndarray:
        """Ground truth [theta_x, theta_y] (N, 2) in rad: asin of each diagonal's rise."""
        return self._cached("tilt", lambda: self.tilt_of(self.rotation_matrix[:, 2]))

    @property
    def rest_tilt_rad(self) -> np.ndarray:
        """Tilt (N, 2) the bodies settle to at the current slider positions."""
        a, b = self.w[:, 0], self.w[:, 1]
        return self.tilt_of(rotation_matrices(a, b, *_rotation_coefficients(a, b))[:, 2])

    def tilt_of(self, up: np.ndarray) -> np.ndarray:
        """[theta_x, theta_y] (N, 2) of world-up vectors (N, 3) in the body frames."""
        tilt: np.ndarray = np.arcsin(np.einsum("nki,ni->nk", self._diagonals, up))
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
        return self._cached(
            "omega", lambda: body_rates(*self._coefficients, self.x[:, 6], self.x[:, 7])
        )

    @property
    def acceleration_q(self) -> np.ndarray:
        """Second derivatives (N, 4) of q = [s_x, s_y, r_x, r_y]."""

        def make() -> np.ndarray:
            acc: np.ndarray = np.einsum(
                "nij,nj->ni", self._accel, np.concatenate([self.x, self.w], axis=1)
            )
            if len(self._windy):
                acc += (self._accel_f @ self.force_n[:, :, None])[..., 0]
            return acc

        return self._cached("qdd", make)

    @property
    def specific_force_m_s2(self) -> np.ndarray:
        """Specific force a - g (N, 3) at the inclinometer mounts (top-surface centre), body."""
        return self._cached("sf", self._specific_force)

    def _specific_force(self) -> np.ndarray:
        # f = R^T (s'' + alpha x c + omega x (omega x c) + g z) with c = R m (G -> mount) and
        # alpha = (r_x'', r_y'', 0), taken into the body frame: R^T (alpha x R m) =
        # (R^T alpha) x m and R^T (omega x (omega x R m)) = w (w . m) - m |w|^2, w = R^T omega.
        qdd = self.acceleration_q
        world = np.zeros((self.n, 2, 3))  # rows: s'' + g z, alpha
        world[:, 0, :2] = qdd[:, :2]
        world[:, 0, 2] = self._gravity
        world[:, 1, :2] = qdd[:, 2:]
        body = np.einsum("nji,nkj->nki", self.rotation_matrix, world)
        m = self._mount_from_cog
        w = self.angular_velocity_rad_s
        spin = w * np.einsum("ni,ni->n", w, m)[:, None] - m * np.einsum("ni,ni->n", w, w)[:, None]
        force: np.ndarray = (
            body[:, 0] + np.einsum("ijk,nj,nk->ni", _LEVI_CIVITA, body[:, 1], m) + spin
        )
        return force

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
        self._all_settled = True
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
            self._all_settled = bool(self._settled.all())


def _rotation_coefficients(
    a: np.ndarray, b: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """sin(t)/t, (1-cos t)/t^2, (t-sin t)/t^3 for rotation vectors (a, b, 0), t = |.|."""
    t2 = a * a + b * b
    small = t2 < 1e-8  # series: the closed forms lose all digits near 0
    if not small.any():  # the same values as below, in fewer operations
        t = np.sqrt(t2)
        sin_t = np.sin(t)
        return sin_t / t, (1.0 - np.cos(t)) / t2, (t - sin_t) / (t2 * t)
    t2s = np.where(small, 1.0, t2)
    t = np.sqrt(t2s)
    sin_t = np.sin(t)
    return (
        np.where(small, 1.0 - t2 / 6.0, sin_t / t),
        np.where(small, 0.5 - t2 / 24.0, (1.0 - np.cos(t)) / t2s),
        np.where(small, 1.0 / 6.0 - t2 / 120.0, (t - sin_t) / (t2s * t)),
    )


def rotation_matrices(
    a: np.ndarray, b: np.ndarray, s: np.ndarray, c1: np.ndarray, _c2: object = None
) -> np.ndarray:
    """Rodrigues' formula (N, 3, 3) for yaw-free rotation vectors (a, b, 0).

    s, c1 are the first two of ``_rotation_coefficients(a, b)``.
    """
    r = np.empty((len(a), 3, 3))
    r[:, 0, 0] = 1.0 - c1 * b * b
    r[:, 0, 1] = r[:, 1, 0] = c1 * a * b
    r[:, 0, 2] = s * b
    r[:, 1, 1] = 1.0 - c1 * a * a
    r[:, 1, 2] = -s * a
    r[:, 2, 0] = -s * b
    r[:, 2, 1] = s * a
    r[:, 2, 2] = 1.0 - c1 * (a * a + b * b)
    return r


def body_rates(
    a: np.ndarray,
    b: np.ndarray,
    _s: np.ndarray,
    c1: np.ndarray,
    c2: np.ndarray,
    ad: np.ndarray,
    bd: np.ndarray,
) -> np.ndarray:
    """Body angular velocities (N, 3) J_r(phi) phi' for phi = (a, b, 0), phi' = (ad, bd, 0).

    The middle three are ``_rotation_coefficients(a, b)``.
    """
    w = np.empty((len(a), 3))  # np.stack costs more than its three columns at N = 1
    w[:, 0] = ad + c2 * (-b * b * ad + a * b * bd)
    w[:, 1] = bd + c2 * (a * b * ad - a * a * bd)
    w[:, 2] = -c1 * (a * bd - b * ad)
    return w
