"""Closed-loop runs per spec on the batched engine, in batches over processes, with a
progress bar."""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Iterable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from cable_rig_sim.params import RigParams
from leveling_evaluation.episodes import CONTROLLERS, EpisodeSpec, simulate

__all__ = ["CONTROLLERS", "RunResult", "RunSpec", "run_all", "run_one"]

SAMPLE_PERIOD_S = 0.1  # time series kept per run, for figures and the STD of Fig 8
# Runs per batch: enough to batch, few enough for a progress bar and for both processes to
# share the protocol's 40 runs. Fixed, so a run's last bits do not depend on the machine.
CHUNK_RUNS = 20


@dataclass(frozen=True)
class RunSpec:
    """One episode: which controller, which payload and start, which noise seed."""

    controller: str
    initial_deg: tuple[float, float]
    seed: int
    payload_mass_kg: float = 50.0
    cog_depth_m: float = 0.2
    noise_std_deg: float = 0.03
    duration_s: float = 30.0
    model_path: str = ""
    engine: str = "native"  # the rig's engine (cable_rig_sim.engines)
    tags: dict[str, object] = field(default_factory=dict)

    def episode(self) -> EpisodeSpec:
        """The episode of this run (episodes.simulate's spec)."""
        return EpisodeSpec(
            self.controller,
            self.initial_deg,
            seed=self.seed,
            model_path=self.model_path,
            payload_mass_kg=self.payload_mass_kg,
            cog_depth_m=self.cog_depth_m,
            noise_std_deg=self.noise_std_deg,
            duration_s=self.duration_s,
            engine=self.engine,
        )


@dataclass(frozen=True)
class RunResult:
    """What a run gives back: settling and a decimated trajectory."""

    spec: RunSpec
    settle_s: float | None  # true tilt below 0.2 deg from here on; None if never
    settle_measured_s: float | None
    final_true_deg: tuple[float, float]
    travel_floor_s: float  # largest unit travel / speed limit
    t_s: np.ndarray  # (K,) every SAMPLE_PERIOD_S
    true_deg: np.ndarray  # (K, 2)
    unit_pos_mm: np.ndarray  # (K, 2)


def _seconds(value: float) -> float | None:
    return None if math.isinf(value) else float(value)


def _run_chunk(specs: Sequence[RunSpec]) -> list[RunResult]:
    """Runs of one duration as one batch (episodes.simulate)."""
    batch = simulate([s.episode() for s in specs], SAMPLE_PERIOD_S)
    speed_mps = RigParams().unit_speed_limit_mps  # the runs do not vary the units
    return [
        RunResult(
            spec,
            _seconds(batch.settle_s[i]),
            _seconds(batch.settle_measured_s[i]),
            (float(batch.final_true_deg[i, 0]), float(batch.final_true_deg[i, 1])),
            float(batch.travel_m[i]) / speed_mps,
            batch.t_s.copy(),
            batch.true_deg[i],
            batch.unit_pos_m[i] * 1e3,
        )
        for i, spec in enumerate(specs)
    ]


def run_one(spec: RunSpec) -> RunResult:
    """Run one spec in this process (no ROS)."""
    return _run_chunk([spec])[0]


def run_all(
    specs: Iterable[RunSpec], jobs: int | None = None, label: str = "runs"
) -> list[RunResult]:
    """Run every spec, in batches of CHUNK_RUNS runs of one duration over ``jobs`` processes
    (default: all cores), in order. A run's numbers do not depend on its batch (to the
    rounding of the network's matrix products over a batch, about 1e-13 deg)."""
    specs = list(specs)
    jobs = jobs or os.cpu_count() or 1
    by_duration: dict[float, list[int]] = {}
    for i, s in enumerate(specs):
        by_duration.setdefault(s.duration_s, []).append(i)
    chunks = [
        rows[k : k + CHUNK_RUNS]
        for rows in by_duration.values()
        for k in range(0, len(rows), CHUNK_RUNS)
    ]
    results: dict[int, RunResult] = {}
    start = time.monotonic()

    def collect(rows: list[int], chunk: list[RunResult]) -> None:
        results.update(zip(rows, chunk, strict=True))
        progress(label, len(results), len(specs), start)

    work = [[specs[i] for i in rows] for rows in chunks]
    if jobs == 1:
        iterator: Iterator[list[RunResult]] = map(_run_chunk, work)
        for rows, chunk in zip(chunks, iterator, strict=True):
            collect(rows, chunk)
    else:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            for rows, chunk in zip(chunks, pool.map(_run_chunk, work), strict=True):
                collect(rows, chunk)
    return [results[i] for i in range(len(specs))]


def progress(label: str, done: int, total: int, start: float) -> None:
    """One progress bar line on stderr, redrawn in place; a newline when done."""
    width = 30
    filled = round(width * done / total)
    elapsed = time.monotonic() - start
    end = "\n" if done == total else ""
    sys.stderr.write(
        f"\r{label:>8} [{'#' * filled}{'.' * (width - filled)}] {done}/{total} {elapsed:5.1f} s{end}"
    )
    sys.stderr.flush()
