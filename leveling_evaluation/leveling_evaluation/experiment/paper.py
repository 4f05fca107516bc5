"""The paper's protocol (Section 3): four start angles, five runs each, T2FNN and T1FNN.

Runs of the same start and index share their seed across the networks (common random
numbers: the same sensor noise and gusts), so the comparison is paired; the seeds of
different runs are independent.
"""

from __future__ import annotations

from typing import TypedDict

import numpy as np

from . import stats
from .runs import RunResult, RunSpec

PAPER_STARTS_DEG: tuple[tuple[float, float], ...] = (
    (5.8, 2.7),
    (-5.6, -2.6),
    (5.0, 5.0),
    (-5.0, -5.0),
)
NETWORKS = ("t2fnn", "t1fnn")
RUNS_PER_START = 5


def paper_specs(
    seed: int, model_path: str = "", runs: int = RUNS_PER_START, engine: str = "native"
) -> list[RunSpec]:
    specs = []
    for s, start in enumerate(PAPER_STARTS_DEG):
        for r in range(runs):
            run_seed = seed * 10_000 + s * 100 + r
            for network in NETWORKS:
                specs.append(
                    RunSpec(network, start, run_seed, model_path=model_path, engine=engine)
                )
    return specs


def across_run_std_deg(results: list[RunResult]) -> np.ndarray:
    """(K, 2): the standard deviation of theta(t) across runs at each time (Fig 8)."""
    stack = np.stack([r.true_deg for r in results])  # (runs, K, 2)
    return stack.std(axis=0, ddof=1)


def summarise(results: list[RunResult]) -> dict[str, dict[str, object]]:
    """Per network: settling statistics and the time-averaged across-run STD (Fig 8)."""
    summary: dict[str, dict[str, object]] = {}
    for network in NETWORKS:
        mine = [r for r in results if r.spec.controller == network]
        settles = [r.settle_s for r in mine]
        levelled = [s for s in settles if s is not None]
        stds = []
        for start in PAPER_STARTS_DEG:
            group = [r for r in mine if r.spec.initial_deg == start]
            if len(group) >= 2:
                stds.append(across_run_std_deg(group).mean(axis=0))
        std_xy = np.mean(stds, axis=0) if stds else np.full(2, np.nan)
        summary[network] = {
            "runs": len(mine),
            "levelled_within_20_s": sum(1 for s in settles if s is not None and s <= 20.0),
            "mean_settle_s": float(np.mean(levelled)) if levelled else None,
            "median_settle_s": float(np.median(levelled)) if levelled else None,
            "max_settle_s": float(np.max(levelled)) if len(levelled) == len(settles) else None,
            "mean_std_deg": float(std_xy.mean()),
            "mean_std_theta_x_deg": float(std_xy[0]),
            "mean_std_theta_y_deg": float(std_xy[1]),
            "mean_travel_floor_s": float(np.mean([r.travel_floor_s for r in mine])),
        }
    return summary


class Comparison(TypedDict):
    n_pairs: int
    window_s: float
    std_ratio: stats.Interval
    verdict: str
    settle_diff_s: stats.Interval


def comparison(
    results: list[RunResult], seed: int, n_boot: int = 2000, window_s: float = 20.0
) -> Comparison:
    """T2/T1 across-run STD ratio (over the first `window_s`, the study's episode length)
    and mean settling difference of the protocol, with 95 % paired-bootstrap intervals
    (pairs resampled within each start, as in the study)."""
    t2 = [r for r in results if r.spec.controller == "t2fnn"]
    t1 = [r for r in results if r.spec.controller == "t1fnn"]
    if [(r.spec.initial_deg, r.spec.seed) for r in t2] != [
        (r.spec.initial_deg, r.spec.seed) for r in t1
    ]:
        raise ValueError("the protocol's T2FNN and T1FNN runs are not paired")
    strata = np.array([PAPER_STARTS_DEG.index(r.spec.initial_deg) for r in t2])
    x2, x1 = (np.stack([r.true_deg[r.t_s <= window_s + 1e-9] for r in rs]) for rs in (t2, t1))
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(0x9A9E5,)))
    boot = stats.resample(strata, n_boot, rng)
    est = stats.spread(x2, strata) / stats.spread(x1, strata)
    ratio = stats.interval(
        est, stats.ratio(stats.boot_spread(x2, boot), stats.boot_spread(x1, boot))
    )
    horizon = [r.spec.duration_s for r in t2]
    diff = np.array(
        [
            min(a.settle_s if a.settle_s is not None else h, h)
            - min(b.settle_s if b.settle_s is not None else h, h)
            for a, b, h in zip(t2, t1, horizon, strict=True)
        ]
    )
    return {
        "n_pairs": len(t2),
        "window_s": window_s,
        "std_ratio": ratio,
        "verdict": stats.verdict(ratio["ci95"]),
        "settle_diff_s": stats.interval(float(diff.mean()), stats.boot_mean(diff, boot)),
    }
