"""Noisy training data: models trained from sloppier operators, T2FNN against T1FNN.

The paper's third source of uncertainty is the training data itself, taken from manual
adjustment. Here the operator of the simulated session (leveling_controller.training.manual_session)
leaves each payload "level" within a tolerance drawn from a range; a wider range gives
noisier (theta, u) pairs. For each range a session is simulated, the pairs are the
operator's own read angle and the units' change, with the reading at which the operator
called it level (what t2fnn-train extracts from the bag, taken here from the generator to
skip the recording), an IT2FNN is trained as t2fnn-train does (centres by ILSE, widths from
the data's spread), and it and its T1 counterpart run the first start angle eight times.
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from leveling_controller.training.manual_session import (
    OperatorParams,
    SessionConfig,
    simulate_session,
)
from leveling_controller.training.train import interval_stats
from t2fnn_core import paper_model, train_ilse

from .paper import NETWORKS, across_run_std_deg
from .runs import RunResult, RunSpec

TOLERANCES_DEG: tuple[tuple[float, float], ...] = ((0.1, 0.3), (0.3, 0.8), (0.6, 1.5))
ADJUSTMENTS = 200
START_DEG = (5.8, 2.7)
RUNS = 8
# what each summary row repeats of its model: the data's noise and what training made of it
MODEL_KEYS = (
    "tolerance_deg",
    "pairs",
    "pair_noise_rms_mm",
    "train_rmse_mm",
    "median_width_mm",
    "max_width_mm",
    "median_output_width_mm",
)


def _train(args: tuple[int, tuple[float, float], int, str]) -> dict[str, object]:
    index, tolerance, seed, path = args
    session = simulate_session(
        SessionConfig(adjustments=ADJUSTMENTS),
        OperatorParams(tolerance_deg=tolerance),
        seed,
        lambda *_: None,
    )
    used = [a for a in session if not a.gave_up]
    theta = np.array([a.theta_read_deg for a in used])
    u = np.array([a.u_change_mm for a in used])
    exact = np.array([a.u_level_change_mm for a in used])
    # the reading at which the operator called it level, as t2fnn-train takes from the bag
    theta_end = np.array([a.final_read_deg for a in used])
    result = train_ilse(paper_model(), theta, u, theta_end_deg=theta_end)
    result.model.save(path)
    widths = interval_stats(result, theta, u)
    return {
        "level": index,
        "tolerance_deg": list(tolerance),
        "pairs": len(used),
        "pair_noise_rms_mm": float(np.sqrt(np.mean(np.sum((u - exact) ** 2, axis=1)))),
        "train_rmse_mm": float(result.rmse_history[-1]),
        # what the interval weights learned from the data (docs/core.md, "Interval widths")
        **{k: widths[k] for k in MODEL_KEYS[4:]},
        "model_path": path,
    }


def train_models(out: Path, seed: int, jobs: int | None) -> list[dict[str, object]]:
    """One trained model per tolerance range, sessions simulated in parallel."""
    out.mkdir(parents=True, exist_ok=True)
    tasks = [
        (i, tol, seed * 100 + i, str(out / f"model_tolerance{i}.json"))
        for i, tol in enumerate(TOLERANCES_DEG)
    ]
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        return list(pool.map(_train, tasks))


def specs(models: list[dict[str, object]], seed: int) -> list[RunSpec]:
    return [
        RunSpec(
            net,
            START_DEG,
            seed * 10_000 + 2_000 + r,
            model_path=str(m["model_path"]),
            tags={"level": m["level"]},
        )
        for m in models
        for r in range(RUNS)
        for net in NETWORKS
    ]


def summarise(models: list[dict[str, object]], results: list[RunResult]) -> list[dict[str, object]]:
    rows = []
    for m in models:
        for net in NETWORKS:
            mine = [
                r
                for r in results
                if r.spec.controller == net and r.spec.tags["level"] == m["level"]
            ]
            settles = [r.settle_s for r in mine]
            late = np.concatenate([np.abs(r.true_deg[r.t_s >= 10.0]).ravel() for r in mine])
            rows.append(
                {
                    **{k: m[k] for k in MODEL_KEYS},
                    "network": net,
                    "runs": len(mine),
                    "levelled_within_20_s": sum(1 for s in settles if s is not None and s <= 20.0),
                    "mean_settle_s": float(np.mean([s for s in settles if s is not None]))
                    if any(s is not None for s in settles)
                    else None,
                    "mean_std_deg": float(across_run_std_deg(mine).mean()),
                    "mean_abs_tilt_after_10_s_deg": float(late.mean()),
                }
            )
    return rows
