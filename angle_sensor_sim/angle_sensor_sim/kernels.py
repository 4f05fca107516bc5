"""The inclinometer's signal chain as compiled row loops (numba), for `InclinometerBatch`.

One call per input sample costs about a microsecond at any N, where numpy's per-call
overhead on small arrays cost tens (issue 20): the lockstep runner, one episode and the
sensor node run with N = 1. Each formula is written once, here; the batch class keeps
the state arrays and the random streams (numpy Generators, refilled in blocks outside).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# Samples closer than this to the output grid count as on it (float time stamps).
TIME_TOL_S = 1e-6


@njit(cache=True, error_model="numpy")
def raw_angle_deg(axis: np.ndarray, f: np.ndarray, inv_g: float) -> float:
    """asin(e . f / g) in deg, the sine clipped to [-1, 1]."""
    sine = (axis[0] * f[0] + axis[1] * f[1] + axis[2] * f[2]) * inv_g
    return math.degrees(math.asin(min(max(sine, -1.0), 1.0)))


@njit(cache=True, error_model="numpy")
def raw_angles(axes: np.ndarray, f: np.ndarray, inv_g: np.ndarray, out: np.ndarray) -> None:
    """[theta_x, theta_y] (N, 2) deg of specific forces f (N, 3) on axes (N, 2, 3)."""
    for n in range(f.shape[0]):
        for k in range(2):
            out[n, k] = raw_angle_deg(axes[n, k], f[n], inv_g[n])


@njit(cache=True, error_model="numpy")
def accept(t_s: float, f: np.ndarray, last_t_s: np.ndarray, ok: np.ndarray) -> tuple[int, int]:
    """Which rows' inputs are usable (a finite time and force) into ``ok``; returns how many
    are, and how many of those go back in time (their row must restart first)."""
    n_ok = n_back = 0
    for n in range(f.shape[0]):
        ok[n] = (
            math.isfinite(t_s)
            and math.isfinite(f[n, 0])
            and math.isfinite(f[n, 1])
            and math.isfinite(f[n, 2])
        )
        if ok[n]:
            n_ok += 1
            n_back += t_s < last_t_s[n]
    return n_ok, n_back


@njit(cache=True, error_model="numpy")
def filter_rows(
    t_s: float, f: np.ndarray, ok: np.ndarray, axes: np.ndarray, inv_g: np.ndarray,
    tau_s: np.ndarray, filtered: np.ndarray, last_t_s: np.ndarray, started: np.ndarray,
    t0_s: np.ndarray, last_sample_s: np.ndarray,
) -> bool:  # fmt: skip
    """Feed the usable rows' inputs to their first-order low-pass, discretised exactly over
    the actual interval; a row's first input starts its filter settled (no transient).
    Returns whether a row started."""
    any_started = False
    for n in range(f.shape[0]):
        if not ok[n]:
            continue
        if started[n]:
            gain = 1.0 - math.exp(-(t_s - last_t_s[n]) / tau_s[n])  # both axes' filters
            for k in range(2):
                raw = raw_angle_deg(axes[n, k], f[n], inv_g[n])
                filtered[n, k] = filtered[n, k] + gain * (raw - filtered[n, k])
        else:
            for k in range(2):
                filtered[n, k] = raw_angle_deg(axes[n, k], f[n], inv_g[n])
            started[n] = any_started = True
            t0_s[n] = last_sample_s[n] = t_s
        last_t_s[n] = t_s
    return any_started


@njit(cache=True, error_model="numpy")
def due_rows(
    t_s: float, ok: np.ndarray, t0_s: np.ndarray, period_s: np.ndarray,
    next_index: np.ndarray, due: np.ndarray,
) -> tuple[int, float]:  # fmt: skip
    """Rows whose next output grid point t0 + k * period has come into ``due``; their grid
    index moves past t_s (grid points that passed without an input are skipped). Returns
    how many are due and the earliest grid point still to come over all rows."""
    n_due = 0
    next_due_s = math.inf
    for n in range(ok.shape[0]):
        grid_s = t0_s[n] + next_index[n] * period_s[n] - TIME_TOL_S
        due[n] = ok[n] and t_s >= grid_s
        if due[n]:
            n_due += 1
            next_index[n] = int((t_s - t0_s[n] + TIME_TOL_S) / period_s[n]) + 1
            grid_s = t0_s[n] + next_index[n] * period_s[n] - TIME_TOL_S
        next_due_s = min(next_due_s, grid_s)
    return n_due, next_due_s


@njit(cache=True, error_model="numpy")
def sample_rows(
    t_s: float, due: np.ndarray, filtered: np.ndarray, bias: np.ndarray,
    noise_std: np.ndarray, range_deg: np.ndarray, resolution_deg: np.ndarray,
    dropout: np.ndarray, drift: np.ndarray, noise: np.ndarray, uniform: np.ndarray,
    walk: np.ndarray, draw: np.ndarray, drift_deg: np.ndarray, last_sample_s: np.ndarray,
    dropouts: np.ndarray, out: np.ndarray,
) -> int:  # fmt: skip
    """The due rows' samples into ``out`` (NaN on a dropout): bias, drift (a random walk
    of variance drift^2 * t), white noise, saturation, then quantisation kept within the
    range. Each sample takes one draw of its row's blocks. Returns -1, having changed
    nothing, if a due row's blocks are used up (refill them and call again), else 0."""
    for n in range(due.shape[0]):
        if due[n] and draw[n] == noise.shape[1]:
            return -1
    for n in range(due.shape[0]):
        if not due[n]:
            continue
        d = draw[n]
        draw[n] = d + 1
        if drift[n] > 0.0:
            step = drift[n] * math.sqrt(max(t_s - last_sample_s[n], 0.0))
            for k in range(2):
                drift_deg[n, k] += step * walk[n, d, k]
        last_sample_s[n] = t_s
        r = range_deg[n]
        drop = uniform[n, d] < dropout[n]
        dropouts[n] += drop
        for k in range(2):
            value = filtered[n, k] + bias[n, k] + drift_deg[n, k]
            value = min(max(value + noise[n, d, k] * noise_std[n], -r), r)
            step_deg = resolution_deg[n]
            if step_deg > 0.0:  # saturated first, so value / step stays small
                value = min(max(np.rint(value / step_deg) * step_deg, -r), r)
            out[n, k] = math.nan if drop else value
    return 0
