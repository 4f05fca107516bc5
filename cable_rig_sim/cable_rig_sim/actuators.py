"""Linear motion units: a time-optimal position loop under speed and acceleration limits,
and the play (backlash) of the lead screw between the motor and the slider."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit


def unit_step(
    pos_m: np.ndarray | float,
    vel_m_s: np.ndarray | float,
    target_m: np.ndarray | float,
    dt_s: float,
    speed_limit_m_s: np.ndarray | float,
    accel_limit_m_s2: np.ndarray | float,
) -> tuple[np.ndarray, np.ndarray]:
    """Advance units by one step, elementwise over arrays; returns new (position, velocity).

    The velocity is held over the step (position += v * dt). The commanded speed is the
    largest one from which braking at the acceleration limit, one step at a time, still
    stops on the target: with n braking steps of dv = a*dt the distance is a*dt^2*n(n+1)/2.
    That exact discrete rule brakes in time, so a unit never passes a fixed target and never
    exceeds either limit. Only a reversal while moving can carry it past a new target by
    the unavoidable braking distance v^2/(2a) (0.5 mm at the default limits).
    """
    pos, vel, target, vmax, amax = np.broadcast_arrays(
        *(np.asarray(v, dtype=float) for v in (pos_m, vel_m_s, target_m, speed_limit_m_s, accel_limit_m_s2))
    )  # fmt: skip
    new_pos, new_vel = np.empty(pos.shape), np.empty(pos.shape)
    _unit_steps(pos.ravel(), vel.ravel(), target.ravel(), dt_s, vmax.ravel(), amax.ravel(),
                new_pos.reshape(-1), new_vel.reshape(-1))  # fmt: skip
    return new_pos, new_vel


@njit(cache=True, error_model="numpy")
def unit_step_one(
    pos: float, vel: float, target: float, dt_s: float, vmax: float, amax: float
) -> tuple[float, float]:
    """`unit_step` of one unit (compiled; the rig's substep kernel calls it too)."""
    err = target - pos
    dv = amax * dt_s
    dist = abs(err)
    if dist < 1e-12 and abs(vel) <= dv * (1.0 + 1e-9):  # arrived, 1 pm: no dither
        return target, 0.0
    n_brake = 0.5 * (math.sqrt(1.0 + 8.0 * dist / (dv * dt_s)) - 1.0)
    speed = min(min(vmax, dv * n_brake), dist / dt_s)
    new_vel = min(max(math.copysign(speed, err), vel - dv), vel + dv)
    # Rounding can leave |vel| a hair above the limit; the limit is a hard cap.
    new_vel = min(max(new_vel, -vmax), vmax)
    new_pos = pos + new_vel * dt_s
    if (target - new_pos) * err < 0.0:  # only by rounding: the rule never aims past the target
        new_pos = target
    return new_pos, new_vel


@njit(cache=True, error_model="numpy")
def _unit_steps(
    pos: np.ndarray,
    vel: np.ndarray,
    target: np.ndarray,
    dt_s: float,
    vmax: np.ndarray,
    amax: np.ndarray,
    new_pos: np.ndarray,
    new_vel: np.ndarray,
) -> None:
    for i in range(pos.shape[0]):
        new_pos[i], new_vel[i] = unit_step_one(pos[i], vel[i], target[i], dt_s, vmax[i], amax[i])


def check_targets(target_pos_m: Sequence[float] | np.ndarray) -> np.ndarray:
    """Absolute targets [unit_x, unit_y] in m as an array (either engine's ``command``).

    Raises:
        ValueError: not exactly 2 values, or a value is not finite.
    """
    target = np.asarray(target_pos_m, dtype=float)
    if target.shape != (2,):
        raise ValueError(f"expected 2 targets [unit_x, unit_y] in m, got shape {target.shape}")
    if not np.all(np.isfinite(target)):
        raise ValueError(f"targets must be finite, got {target.tolist()}")
    return target


MAX_BACKLASH_MM = 10.0


def check_backlash_mm(values: Sequence[float]) -> np.ndarray:
    """Lead-screw plays in mm as an array; ValueError unless each is finite, 0 to 10 mm."""
    play = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(play)) or np.any(play < 0.0) or np.any(play > MAX_BACKLASH_MM):
        raise ValueError(
            f"unit_backlash_mm must be finite, 0 to {MAX_BACKLASH_MM:g} mm, got {play.tolist()}"
        )
    return play


def backlash(slider_m: np.ndarray, motor_m: np.ndarray, play_m: np.ndarray) -> np.ndarray:
    """Slider positions after the motor moved to ``motor_m``: the play operator.

    A lead-screw nut has a gap of ``play_m`` between its flanks. Friction (the slider is
    clamped to a loaded cable) holds the slider where it is until the screw takes up the
    gap and pushes it, so the slider stays within +-play/2 of the motor's position and only
    moves when pushed. A reversal therefore turns the motor through the whole play before
    the slider (and the payload) moves.
    """
    half = 0.5 * play_m
    slider: np.ndarray = np.minimum(np.maximum(slider_m, motor_m - half), motor_m + half)
    return slider
