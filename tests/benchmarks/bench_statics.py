"""Benchmark of the compiled statics kernels: what compiling costs, and what it buys.

Run: ``.venv/bin/python -m tests.benchmarks.bench_statics``.

- First run and later runs: a fresh process compiling the kernels into an empty numba
  cache (``compile_kernels``, as ``make venv`` does), then a second process loading them
  from that cache, beside a process that imports the same modules without calling them.
- The tracking step (`statics.track_bridle`, the rig's statics at every physics substep)
  against the numpy array code it replaced, in its common case (one Newton iteration, no
  leg turning taut or slack, written out below as it was), at N = 1, 10 and 500 rows:
  microseconds per call, medians of repeats, same run.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

from cable_rig_sim.statics import Bridle, solve_bridle, track_bridle
from tests.cable_rig_sim.test_batch import payloads

_COMPILE = "from cable_rig_sim.statics import compile_kernels; compile_kernels()"
_IMPORT = "import cable_rig_sim.statics"


def _process_s(code: str, cache_dir: str) -> float:
    env = {**os.environ, "NUMBA_CACHE_DIR": cache_dir}
    start = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], env=env, check=True)
    return time.perf_counter() - start


def compile_times() -> None:
    with tempfile.TemporaryDirectory() as cache:
        imported = statistics.median(_process_s(_IMPORT, cache) for _ in range(3))
        first = _process_s(_COMPILE, cache)
        later = statistics.median(_process_s(_COMPILE, cache) for _ in range(3))
    print(
        f"statics kernels: first run {first:.1f} s (compiling into an empty cache), later runs "
        f"{later:.2f} s (loaded from the cache), a process importing them without a call "
        f"{imported:.2f} s: {later - imported:.2f} s to load"
    )


def numpy_track(b: Bridle, u: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The array code before the kernels: one Newton step with the energy's gradient and
    Hessian as numpy operations over all rows, solved by the adjugate. Returns the new hooks
    and the rows where a leg turned taut or slack (the kernel iterates those on)."""
    lengths, g = b.lengths_m(u), b.cog_m(u)
    k = b.stiffness_n_per_m[:, None]
    diff = h[:, None, :] - b.corners_m
    r = np.sqrt(np.einsum("nij,nij->ni", diff, diff))
    stretch = np.maximum(r - lengths, 0.0)
    taut = stretch > 0.0
    ratio = np.where(taut, lengths / r, 0.0)
    hg = h - g
    rho2 = np.einsum("ni,ni->n", hg, hg)
    pull = b.weight_n / np.sqrt(rho2)
    grad = np.einsum("ni,nij->nj", k * stretch / r, diff) - pull[:, None] * hg
    scaled = diff * (k * ratio / (r * r))[..., None]
    m = np.swapaxes(scaled, 1, 2) @ diff
    iso = np.sum(k * (taut - ratio), axis=1) - pull
    m[:, [0, 1, 2], [0, 1, 2]] += iso[:, None]
    m += (pull / rho2)[:, None, None] * (hg[:, :, None] * hg[:, None, :])
    a, bb, c = m[:, 0, 0], m[:, 0, 1], m[:, 0, 2]
    d, e, f = m[:, 1, 1], m[:, 1, 2], m[:, 2, 2]
    co_a, co_b, co_c = d * f - e * e, c * e - bb * f, bb * e - c * d
    co_d, co_e, co_f = a * f - c * c, bb * c - a * e, a * d - bb * bb
    inv_det = 1.0 / (a * co_a + bb * co_b + c * co_c)
    step = np.empty_like(h)
    step[:, 0] = (co_a * grad[:, 0] + co_b * grad[:, 1] + co_c * grad[:, 2]) * inv_det
    step[:, 1] = (co_b * grad[:, 0] + co_d * grad[:, 1] + co_e * grad[:, 2]) * inv_det
    step[:, 2] = (co_c * grad[:, 0] + co_e * grad[:, 1] + co_f * grad[:, 2]) * inv_det
    new: np.ndarray = h - step
    diff = new[:, None, :] - b.corners_m
    kink = (np.sqrt(np.einsum("nij,nij->ni", diff, diff)) > lengths) != taut
    return new, kink.any(axis=1)


def _us_per_call(fn, calls: int) -> float:  # type: ignore[no-untyped-def]
    times = []
    for _ in range(5):
        start = time.perf_counter()
        for _ in range(calls):
            fn()
        times.append((time.perf_counter() - start) / calls * 1e6)
    return statistics.median(times)


def tracking() -> None:
    for n in (1, 10, 500):
        params = payloads(n, seed=5)
        b = Bridle.of(params, np.array([p.cog_offset_m for p in params]))
        u = np.random.default_rng(3).uniform(-0.1, 0.1, (n, 2))
        h = solve_bridle(b, u).hook_m
        u2 = u + 2e-5  # one physics step's move
        before_new, kink = numpy_track(b, u2, h)
        np.testing.assert_allclose(track_bridle(b, u2, h)[0][~kink], before_new[~kink], atol=1e-12)
        calls = max(20, 20_000 // n)
        kernel = _us_per_call(lambda: track_bridle(b, u2, h), calls)  # noqa: B023
        before = _us_per_call(lambda: numpy_track(b, u2, h), calls)  # noqa: B023
        print(
            f"tracking step, N = {n}: kernel {kernel:.1f} us, numpy arrays {before:.1f} us: "
            f"{before / kernel:.1f}x"
        )


def main() -> None:
    compile_times()
    tracking()


if __name__ == "__main__":
    main()
