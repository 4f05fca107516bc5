"""One closed-loop run per spec, many in parallel over processes, with a progress bar."""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from functools import cache

import numpy as np

from angle_sensor_sim.model import Inclinometer, InclinometerParams
from cable_rig_sim.engines import make_rig
from cable_rig_sim.params import RigParams
from leveling_controller.policy import InverseModel, load_inverse_model
from leveling_evaluation.lockstep import EpisodeConfig, run_episode, run_loop

from .baseline import CrossedPI

CONTROLLERS = ("t2fnn", "t1fnn", "pi")
SAMPLE_PERIOD_S = 0.1  # time series kept per run, for figures and the STD of Fig 8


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


@cache
def _network(model_path: str, network: str) -> InverseModel:
    return load_inverse_model(model_path or None, network)


def run_one(spec: RunSpec) -> RunResult:
    """Run one spec in this process (the pure lockstep path: no ROS)."""
    rig = RigParams(
        payload_mass_kg=spec.payload_mass_kg,
        cog_offset_m=(0.0, 0.0, -spec.cog_depth_m),
        initial_tilt_deg=spec.initial_deg,
    )
    sensor = InclinometerParams(noise_std_deg=spec.noise_std_deg)
    config = EpisodeConfig(
        rig=rig, sensor=sensor, duration_s=spec.duration_s, seed=spec.seed, engine=spec.engine
    )
    if spec.controller == "pi":
        result = run_loop(
            make_rig(spec.engine, rig, spec.seed),
            Inclinometer(sensor, seed=spec.seed),
            CrossedPI(),
            spec.duration_s,
            config.physics_dt_s,
            config.control_rate_hz,
        )
    else:
        result = run_episode(_network(spec.model_path, spec.controller), config)
    every = max(1, round(SAMPLE_PERIOD_S / config.physics_dt_s))
    settle = result.settling_time_s()
    settle_measured = result.settling_time_s(measured=True)
    travel_m = float(np.max(np.abs(result.unit_pos_m[-1] - result.unit_pos_m[0])))
    return RunResult(
        spec,
        None if math.isinf(settle) else settle,
        None if math.isinf(settle_measured) else settle_measured,
        (float(result.final_true_deg[0]), float(result.final_true_deg[1])),
        travel_m / rig.unit_speed_limit_mps,
        result.t_s[every - 1 :: every].copy(),
        result.true_deg[every - 1 :: every].copy(),
        result.unit_pos_m[every - 1 :: every] * 1e3,
    )


def run_all(
    specs: Iterable[RunSpec], jobs: int | None = None, label: str = "runs"
) -> list[RunResult]:
    """Run every spec, in parallel over ``jobs`` processes (default: all cores), in order."""
    specs = list(specs)
    jobs = jobs or os.cpu_count() or 1
    results: list[RunResult] = []
    start = time.monotonic()
    if jobs == 1:
        iterator: Iterator[RunResult] = map(run_one, specs)
        for result in iterator:
            results.append(result)
            progress(label, len(results), len(specs), start)
        return results
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        for result in pool.map(run_one, specs, chunksize=1):
            results.append(result)
            progress(label, len(results), len(specs), start)
    return results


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
