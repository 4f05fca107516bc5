"""Figures: Fig 7 (five runs overlaid per network), Fig 8 (across-run STD), sweep settling."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from .paper import NETWORKS, across_run_std_deg
from .runs import CONTROLLERS, RunResult

LABELS = {"t2fnn": "T2FNN", "t1fnn": "T1FNN", "pi": "PI baseline"}


def fmt(value: object, digits: int = 2) -> str:
    """A number for the tables: None (never settled) reads "never"."""
    if value is None:
        return "never"
    return f"{value:.{digits}f}" if isinstance(value, float) else str(value)


def fmt_ci(value: Mapping[str, Any], digits: int = 2) -> str:
    """An estimate with its interval: 0.95 [0.88, 1.02]."""
    est, (lo, hi) = value["estimate"], value["ci95"]
    text = ["n/a" if v is None else f"{v:.{digits}f}" for v in (est, lo, hi)]
    return f"{text[0]} [{text[1]}, {text[2]}]"


def fig7(results: list[RunResult], start: tuple[float, float], path: Path) -> None:
    fig, axes = plt.subplots(2, 2, figsize=(10, 6), sharex=True, sharey="row")
    for col, network in enumerate(NETWORKS):
        runs = [r for r in results if r.spec.controller == network and r.spec.initial_deg == start]
        for axis in range(2):
            ax = axes[axis, col]
            for r in runs:
                ax.plot(r.t_s, r.true_deg[:, axis], lw=1)
            ax.axhspan(-0.2, 0.2, color="0.85", zorder=0)
            ax.set_ylabel(f"theta_{'xy'[axis]} (deg)")
            ax.grid(alpha=0.3)
        axes[0, col].set_title(f"{LABELS[network]}: {len(runs)} runs from {start} deg")
        axes[1, col].set_xlabel("t (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fig8(results: list[RunResult], start: tuple[float, float], path: Path) -> None:
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.5), sharey=True)
    for network in NETWORKS:
        runs = [r for r in results if r.spec.controller == network and r.spec.initial_deg == start]
        std = across_run_std_deg(runs)
        for axis in range(2):
            axes[axis].plot(runs[0].t_s, std[:, axis], label=LABELS[network])
    for axis in range(2):
        axes[axis].set_title(f"STD of theta_{'xy'[axis]}(t) across runs, start {start} deg")
        axes[axis].set_xlabel("t (s)")
        axes[axis].grid(alpha=0.3)
        axes[axis].legend()
    axes[0].set_ylabel("STD (deg)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def sweep_figure(results: list[RunResult], path: Path) -> None:
    fig, ax = plt.subplots(figsize=(7, 4))
    for controller in CONTROLLERS:
        settle = np.sort(
            [
                np.inf if r.settle_s is None else r.settle_s
                for r in results
                if r.spec.controller == controller
            ]
        )
        share = np.arange(1, settle.size + 1) / settle.size
        ax.step(np.minimum(settle, 40.0), share, where="post", label=LABELS[controller])
    ax.axvline(20.0, color="k", ls="--", lw=1)
    ax.set_xlabel("settling time (s), |theta| < 0.2 deg from then on")
    ax.set_ylabel("share of payloads")
    ax.set_xlim(0, 32)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _level_position(value: object) -> float | None:
    """A level's place on a numeric axis: a number, or a value equal on both axes."""
    if isinstance(value, int | float):
        return float(value)
    if isinstance(value, list) and value and all(v == value[0] for v in value):
        return float(value[0])
    return None


def study_figure(doc: dict, path: Path) -> None:
    """The T2/T1 across-run STD ratio with its 95 % interval against each factor's level,
    one panel per factor, the nominal condition at the factor's default."""
    factors = doc["factors"]
    nominal = [c for c in doc["conditions"] if c["factor"] == "nominal"]
    if not factors:
        return
    cols = min(3, len(factors))
    rows = -(-len(factors) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.4 * rows), squeeze=False)
    for ax, factor in zip(axes.flat, factors, strict=False):
        mine = [c for c in doc["conditions"] if c["field"] == factor["field"]]
        points = [(factor["default"], "nominal", c) for c in nominal]
        points += [(c["level_value"], str(c["level"]), c) for c in mine]
        positions = [_level_position(v) for v, _, _ in points]
        numeric = [p for p in positions if p is not None]
        if len(numeric) < len(positions):
            numeric = [float(i) for i in range(len(points))]
            ax.set_xticks(numeric, [label for _, label, _ in points], rotation=30)
        else:  # in level order, the nominal among them
            order = np.argsort(numeric, kind="stable")
            numeric, points = [numeric[i] for i in order], [points[i] for i in order]
        est = np.array(
            [
                np.nan if c["std_ratio"]["estimate"] is None else c["std_ratio"]["estimate"]
                for _, _, c in points
            ]
        )
        ci = np.array(
            [[np.nan if v is None else v for v in c["std_ratio"]["ci95"]] for _, _, c in points]
        ).reshape(-1, 2)
        ax.errorbar(numeric, est, yerr=[est - ci[:, 0], ci[:, 1] - est], fmt="o-", capsize=4)
        ax.axhline(1.0, color="k", lw=1, ls="--")
        ax.set_title(factor["name"])
        ax.set_xlabel(f"level ({factor['unit']})" if factor["unit"] else "level")
        ax.set_ylabel("STD ratio T2FNN / T1FNN")
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(factors) :]:
        ax.set_visible(False)
    fig.suptitle(f"95 % paired-bootstrap intervals, {doc['episodes']} pairs per condition")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
