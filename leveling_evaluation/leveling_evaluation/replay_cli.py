"""leveling-replay: run the levelling policy over a recorded bag and compare with the run.

    leveling-replay bags/run1                                  # the model the node defaults to
    leveling-replay bags/run1 --model new.json --out out/replay   # CSV + PNG of u(t)
    leveling-replay bags/run1 --network t1fnn --set step_fraction=0.2

Prints the summary (decisions, max |command| and |output| differences in mm, state
agreement). Errors (unreadable bag, missing topic, bad model file or option) are one line
on stderr with exit code 1. docs/replay.md explains what is compared and how faithfully.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from collections.abc import Sequence
from dataclasses import fields
from pathlib import Path

import numpy as np

from leveling_bag.cli import run_cli
from leveling_bag.errors import BagError
from leveling_bag.reader import Damage, damage_summary
from leveling_controller.policy import NETWORKS, PolicyConfig, load_inverse_model, model_source
from leveling_evaluation.replay import (
    ReplayError,
    ReplayOptions,
    ReplayResult,
    StepRecord,
    read_events,
    replay_events,
)
from t2fnn_core import ModelFileError

PROG = "leveling-replay"
CSV_NAME = "replay.csv"
PNG_NAME = "replay.png"
CSV_COLUMNS = (
    "t_s",
    "state",
    "recorded_state",
    "recorded_target_x_m",
    "recorded_target_y_m",
    "replay_target_x_m",
    "replay_target_y_m",
    "recorded_u_x_mm",
    "recorded_u_y_mm",
    "replay_u_x_mm",
    "replay_u_y_mm",
    "command_diff_mm",
    "output_diff_mm",
)


def parser() -> argparse.ArgumentParser:
    """The command line of leveling-replay."""
    p = argparse.ArgumentParser(
        prog=PROG,
        description="Replay the levelling controller over a bag's /rig/inclination and "
        "/rig/joint_states and compare with its recorded commands and /leveling/output.",
    )
    p.add_argument("bag", type=Path, help="bag directory or .mcap file")
    p.add_argument(
        "--model", default="", help="model file (default: the shipped model, else the paper preset)"
    )
    p.add_argument("--network", choices=NETWORKS, default="t2fnn", help="default: t2fnn")
    p.add_argument("--out", type=Path, help=f"write {CSV_NAME} and {PNG_NAME} to this directory")
    p.add_argument("--rate-hz", type=float, default=50.0, help="the node's rate_hz (50)")
    p.add_argument(
        "--joint-timeout-s", type=float, default=0.5, help="the node's joint_timeout_s (0.5)"
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="a policy parameter the node ran with, e.g. step_fraction=0.2 (repeatable)",
    )
    p.add_argument(
        "--clock",
        choices=("auto", "sim", "wall"),
        default="auto",
        help="the node's clock: sim (use_sim_time, /clock) or wall; auto detects it",
    )
    p.add_argument(
        "--max-gap",
        type=float,
        default=60.0,
        metavar="S",
        help="refuse a jump in log time longer than S seconds (60)",
    )
    p.add_argument(
        "--skip-damaged",
        action="store_true",
        help="replay every intact chunk of a damaged bag (default: refuse it)",
    )
    p.add_argument(
        "--joint-tie",
        choices=("auto", "before", "after"),
        default="auto",
        help="joint states at a step's sim time came before or after it (auto: infer)",
    )
    return p


def policy_config(settings: Sequence[str]) -> PolicyConfig:
    """PolicyConfig from NAME=VALUE strings.

    Raises:
        ValueError: unknown name, a value that is not a number, or an invalid combination.
    """
    names = {f.name for f in fields(PolicyConfig)}
    values: dict[str, float] = {}
    for item in settings:
        name, sep, text = item.partition("=")
        if not sep or name not in names:
            raise ValueError(
                f"--set {item!r}: expected NAME=VALUE with NAME one of {', '.join(sorted(names))}"
            )
        try:
            values[name] = float(text)
        except ValueError:
            raise ValueError(f"--set {item!r}: {text!r} is not a number") from None
    return PolicyConfig(**values)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of leveling-replay; returns the exit code (0 ok, 1 error)."""
    args = parser().parse_args(argv)
    return run_cli(PROG, lambda: _replay(args))


def _replay(args: argparse.Namespace) -> int:
    try:
        options = ReplayOptions(
            rate_hz=args.rate_hz,
            joint_timeout_s=args.joint_timeout_s,
            policy=policy_config(args.set),
            clock=args.clock,
            joint_tie=args.joint_tie,
            max_gap_s=args.max_gap,
        )
        model = load_inverse_model(args.model, args.network)
    except (ModelFileError, ValueError) as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 1
    skipped: list[Damage] = []
    try:
        events = read_events(
            args.bag, options.topics, skipped.append if args.skip_damaged else None
        )
    except ReplayError:
        raise
    except BagError as exc:
        raise BagError(f"{exc} (or replay its intact chunks with --skip-damaged)") from None
    if skipped:
        print(f"{PROG}: skipped {damage_summary(skipped)}: {skipped[0]}", file=sys.stderr)
    result = replay_events(events, model, options)  # ReplayError: one line via run_cli
    print(f"{args.bag}: {args.network} from {model_source(args.model)}")
    for line in result.summary.lines():
        print(f"  {line}")
    if args.out is not None:
        try:
            args.out.mkdir(parents=True, exist_ok=True)
            write_csv(result, args.out / CSV_NAME)
            write_plot(result, args.out / PNG_NAME)
        except OSError as exc:
            print(f"{PROG}: error: cannot write to {args.out}: {exc.strerror}", file=sys.stderr)
            return 1
        print(f"  wrote {args.out / CSV_NAME} and {args.out / PNG_NAME}")
    return 0


def write_csv(result: ReplayResult, path: Path) -> None:
    """One row per decision: recorded and replayed targets (m), u (mm), differences (mm)."""
    with path.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(CSV_COLUMNS)
        for r in result.records:
            writer.writerow(_row(r))


def _row(r: StepRecord) -> list[str]:
    def pair(values: np.ndarray | None, scale: float = 1.0) -> list[str]:
        return ["", ""] if values is None else [repr(float(v) * scale) for v in values[:2]]

    def diff(value: float) -> str:
        return "" if math.isnan(value) else repr(value)

    return [
        repr(r.t_s),
        r.state,
        r.recorded_state or "",
        *pair(r.recorded_target_m),
        *pair(r.replay_target_m),
        *pair(r.recorded_output_m, 1e3),
        *pair(r.replay_output_m, 1e3),
        diff(r.command_diff_mm),
        diff(r.output_diff_mm),
    ]


def write_plot(result: ReplayResult, path: Path) -> None:
    """u_x(t), u_y(t) recorded vs replayed (mm), and the commanded targets (mm)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 6), sharex=True)
    for col, (attr_rec, attr_rep, label) in enumerate(
        (
            ("recorded_output_m", "replay_output_m", "u"),
            ("recorded_target_m", "replay_target_m", "target"),
        )
    ):
        for axis in range(2):
            ax = axes[axis, col]
            for attr, style, name in ((attr_rec, "-", "recorded"), (attr_rep, "--", "replayed")):
                rows = [
                    (r.t_s, getattr(r, attr)[axis])
                    for r in result.records
                    if getattr(r, attr) is not None
                ]
                if rows:
                    t, v = np.array(rows).T
                    ax.plot(t, v * 1e3, style, lw=1.2, label=name)
            ax.set_ylabel(f"{label}_{'xy'[axis]} (mm)")
            ax.grid(alpha=0.3)
            ax.legend(loc="best", fontsize=8)
        axes[1, col].set_xlabel("t (s)")
    s = result.summary
    axes[0, 0].set_title(f"network output: max |diff| {s.max_output_diff_mm:.3g} mm")
    axes[0, 1].set_title(f"commands: max |diff| {s.max_command_diff_mm:.3g} mm")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
