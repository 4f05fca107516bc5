"""Linear motion units: a time-optimal position loop under speed and acceleration limits."""

from __future__ import annotations

import math


def unit_step(
    pos_m: float,
    vel_m_s: float,
    target_m: float,
    dt_s: float,
    speed_limit_m_s: float,
    accel_limit_m_s2: float,
) -> tuple[float, float]:
    """Advance one unit by one step; returns the new (position, velocity).

    The velocity is held over the step (position += v * dt). The commanded speed is the
    largest one from which braking at the acceleration limit, one step at a time, still
    stops on the target: with n braking steps of dv = a*dt the distance is a*dt^2*n(n+1)/2.
    That exact discrete rule brakes in time, so a unit never passes a fixed target and never
    exceeds either limit. Only a reversal while moving can carry it past a new target by
    the unavoidable braking distance v^2/(2a) (0.5 mm at the default limits).
    """
    err = target_m - pos_m
    dv = accel_limit_m_s2 * dt_s
    dist = abs(err)
    if dist < 1e-12 and abs(vel_m_s) <= dv * (1.0 + 1e-9):  # arrived (1 pm): no dither
        return target_m, 0.0
    n_brake = 0.5 * (math.sqrt(1.0 + 8.0 * dist / (dv * dt_s)) - 1.0)
    speed = min(speed_limit_m_s, dv * n_brake, dist / dt_s)
    desired = math.copysign(speed, err)
    vel = min(max(desired, vel_m_s - dv), vel_m_s + dv)
    # Rounding can leave |vel| a hair above the limit; the limit is a hard cap.
    vel = min(max(vel, -speed_limit_m_s), speed_limit_m_s)
    new_pos = pos_m + vel * dt_s
    if (target_m - new_pos) * err < 0.0:  # only by rounding: the rule never aims past it
        new_pos = target_m
    return new_pos, vel
