"""Figures: Fig 7 (five runs overlaid per network), Fig 8 (across-run STD), sweep settling."""

from __future__ import annotations

from pathlib import Path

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
