"""Sensor noise beyond the inclinometer's spec: does the T2FNN stay more consistent?

The paper's claim (Section 3) is consistency under sensor error and sway. The protocol runs
the first start angle eight times per noise level with paired seeds, for both networks,
and reports the across-run STD and the tilt left after 10 s.
"""

from __future__ import annotations

import numpy as np

from .paper import NETWORKS, across_run_std_deg
from .runs import RunResult, RunSpec

NOISE_LEVELS_DEG = (0.03, 0.1, 0.2)
START_DEG = (5.8, 2.7)
RUNS = 8
SETTLED_FROM_S = 10.0


def noise_specs(seed: int, model_path: str = "") -> list[RunSpec]:
    return [
        RunSpec(
            net, START_DEG, seed * 10_000 + 1_000 + r, noise_std_deg=level, model_path=model_path
        )
        for level in NOISE_LEVELS_DEG
        for r in range(RUNS)
        for net in NETWORKS
    ]


def summarise(results: list[RunResult]) -> list[dict[str, object]]:
    rows = []
    for level in NOISE_LEVELS_DEG:
        for net in NETWORKS:
            mine = [
                r for r in results if r.spec.controller == net and r.spec.noise_std_deg == level
            ]
            late = np.concatenate(
                [np.abs(r.true_deg[r.t_s >= SETTLED_FROM_S]).ravel() for r in mine]
            )
            settles = [r.settle_s for r in mine]
            rows.append(
                {
                    "noise_std_deg": level,
                    "network": net,
                    "runs": len(mine),
                    "levelled_within_20_s": sum(1 for s in settles if s is not None and s <= 20.0),
                    "mean_std_deg": float(across_run_std_deg(mine).mean()),
                    "mean_abs_tilt_after_10_s_deg": float(late.mean()),
                }
            )
    return rows
