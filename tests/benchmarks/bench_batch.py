"""Batched simulator throughput against the per-episode lockstep path, measured in one run.

Run: ``OPENBLAS_NUM_THREADS=1 .venv/bin/python -m tests.benchmarks.bench_batch`` (or
``make bench BENCH=bench_batch``). Episodes: 20 s closed loop (rig physics 5 ms substeps of
10 ms steps, sensor 20 Hz, controller 50 Hz), each with its own payload (mass 20-80 kg,
CoG 0.1-0.5 m deep, start within +-5.5 deg), seed, noise and network (T2FNN and T1FNN
alternating). Rig construction (CoG solve, statics, body model) is inside every timing.
Targets (issue 20; issue 13's were 200 episodes/s and 50x): >= 1,000 episodes/s batched at
N = 1000 on one core, >= 150x real time for a single episode. The MuJoCo engine (issue 18), the same episodes in the same run: >= 50x real
time for one episode, >= 5 episodes/s per core over many payloads.
"""

from __future__ import annotations

import dataclasses
import os
import statistics
import time

import numpy as np

from cable_rig_sim.batch import RigBatch
from cable_rig_sim.physics import RigParams
from leveling_evaluation.episodes import EpisodeSpec, _reference_simulate, simulate

EPISODE_S = 20.0
ROUNDS = 3


def specs(n: int, seed: int = 5) -> list[EpisodeSpec]:
    rng = np.random.default_rng(seed)
    return [
        EpisodeSpec(
            ("t2fnn", "t1fnn")[i % 2],
            (float(rng.uniform(-5.5, 5.5)), float(rng.uniform(-5.5, 5.5))),
            seed=i,
            payload_mass_kg=float(rng.uniform(20.0, 80.0)),
            cog_depth_m=float(rng.uniform(0.1, 0.5)),
            duration_s=EPISODE_S,
        )
        for i in range(n)
    ]


def timed(run: object) -> float:
    """Wall time of run(); the CPU time it took is kept in CPU_S (a shared machine's load
    stretches the wall time, less so the process's own CPU time)."""
    start, cpu = time.perf_counter(), time.process_time()
    run()  # type: ignore[operator]
    CPU_S.append(time.process_time() - cpu)
    return time.perf_counter() - start


CPU_S: list[float] = []


def physics_step_error() -> tuple[float, float]:
    """Max |true tilt| and |accelerometer angle| difference (deg), 5 ms against 0.5 ms."""
    rng = np.random.default_rng(3)
    base = [
        RigParams(
            payload_mass_kg=float(rng.uniform(20, 80)),
            cog_offset_m=(0.0, 0.0, -float(rng.uniform(0.1, 0.5))),
            initial_tilt_deg=(float(rng.uniform(-5, 5)), float(rng.uniform(-5, 5))),
        )
        for _ in range(16)
    ]
    targets = rng.uniform(-0.06, 0.06, (16, 2))
    traces = []
    for dt in (0.005, 0.0005):
        rig = RigBatch([RigParams(**{**p.__dict__, "physics_dt_s": dt}) for p in base], [0] * 16)
        rows = []
        for k in range(1000):
            if k == 50:
                rig.command(targets)
            rig.step(0.01)
            f = rig.specific_force_m_s2
            accel = np.degrees(np.arcsin(np.einsum("nki,ni->nk", rig._diagonals, f) / 9.81))
            rows.append(np.hstack([np.degrees(rig.true_tilt_rad), accel]))
        traces.append(np.array(rows))
    err = np.abs(traces[0] - traces[1])
    return float(err[..., :2].max()), float(err[..., 2:].max())


def main() -> None:
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; wall (CPU) figures")
    simulate(specs(2))  # warm: model loads, code paths
    many = specs(1000)
    n_ref, singles = 6, many[:6]
    # Alternating rounds, medians: one slow spell of a shared machine moves one round only.
    rounds: dict[str, list[tuple[float, float]]] = {"ref": [], "single": []}
    for _ in range(ROUNDS):
        wall = timed(lambda: _reference_simulate(singles))
        rounds["ref"].append((n_ref / wall, n_ref / CPU_S[-1]))
        wall = timed(lambda: [simulate([s]) for s in singles])
        rounds["single"].append((n_ref / wall, n_ref / CPU_S[-1]))
    (ref_rate, ref_cpu), (single_rate, single_cpu) = (
        tuple(statistics.median(col) for col in zip(*rounds[k], strict=True))
        for k in ("ref", "single")
    )
    print(
        f"per-episode lockstep path (reference): {ref_rate:7.2f} ({ref_cpu:.2f}) episodes/s, "
        f"{EPISODE_S * ref_rate:5.1f}x ({EPISODE_S * ref_cpu:.1f}x) real time, {n_ref} episodes, "
        f"medians of {ROUNDS} rounds"
    )
    print(
        f"batched engine, one episode per call:  {single_rate:7.2f} ({single_cpu:.2f}) "
        f"episodes/s, {EPISODE_S * single_rate:5.1f}x ({EPISODE_S * single_cpu:.1f}x) real time "
        f"(target 150x); ratio {single_rate / ref_rate:5.2f} x reference"
    )
    wall = timed(lambda: simulate(many))
    rate = len(many) / wall
    rate_cpu = len(many) / CPU_S[-1]
    print(
        f"batched engine, N = {len(many)} distinct payloads: {rate:7.1f} ({rate_cpu:.1f}) "
        f"episodes/s, {wall:5.2f} s wall (target 1,000/s); ratio {rate / ref_rate:6.1f} x reference"
    )
    mujoco_figures(single_rate, rate, many)
    true_err, accel_err = physics_step_error()
    print(
        f"physics step {RigParams().physics_dt_s * 1e3:g} ms; max error against 0.5 ms over 16 "
        f"payloads, 10 s with a move: true tilt {true_err:.4f} deg, "
        f"accelerometer angle {accel_err:.4f} deg"
    )


def mujoco_figures(native_single_rate: float, native_rate: float, many: list[EpisodeSpec]) -> None:
    """The same episodes on the MuJoCo engine: one per call, distinct payloads, and the
    study's case (the nominal payload at its four starts: rigs of equal params are copied,
    not solved again)."""
    on_mujoco = [dataclasses.replace(s, engine="mujoco") for s in many]
    simulate(on_mujoco[:1])  # warm: mujoco import, first model
    n = 3
    wall = timed(lambda: [simulate([s]) for s in on_mujoco[:n]])
    single = n / wall
    print(
        f"MuJoCo, one episode per call:          {single:7.2f} ({n / CPU_S[-1]:.2f}) episodes/s, "
        f"{EPISODE_S * single:5.1f}x real time (target 50x); "
        f"{native_single_rate / single:5.1f}x the native engine's wall time"
    )
    n = 40
    for label, batch in (
        (f"N = {n} distinct payloads", on_mujoco[:n]),
        (
            f"N = {n}, the study's nominal payload",
            [
                EpisodeSpec(("t2fnn", "t1fnn")[i % 2], start, seed=i, engine="mujoco")
                for i, start in enumerate([(5.8, 2.7), (-5.6, -2.6), (5.0, 5.0), (-5.0, -5.0)] * 10)
            ],
        ),
    ):
        wall = timed(lambda b=batch: simulate(b))
        rate = n / wall
        print(
            f"MuJoCo, {label}: {rate:6.2f} ({n / CPU_S[-1]:.2f}) episodes/s per core "
            f"(target 5/s); the native batched engine {native_rate / rate:5.0f}x faster"
        )


if __name__ == "__main__":
    main()
