"""leveling-experiment: the paper's protocol, a payload sweep and noise studies (lockstep, no ROS).

`paper`, `sweep`, `noise` and `training-noise` each write DIR/results.json, a Markdown
table and figures; `report` turns them into docs/results.md.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from t2fnn_core import ModelFileError

from . import noise, paper, plots, sweep, training_noise
from .runs import RunResult, RunSpec, run_all


def _run_record(r: RunResult) -> dict[str, object]:
    return {
        "network": r.spec.controller,
        "initial_deg": list(r.spec.initial_deg),
        "seed": r.spec.seed,
        "settle_s": r.settle_s,
        "settle_measured_s": r.settle_measured_s,
        "final_true_deg": list(r.final_true_deg),
        "travel_floor_s": r.travel_floor_s,
        "payload_mass_kg": r.spec.payload_mass_kg,
        "cog_depth_m": r.spec.cog_depth_m,
        "noise_std_deg": r.spec.noise_std_deg,
    }


def _run_protocol(
    name: str, out: Path, specs: list[RunSpec], jobs: int | None, **fields: object
) -> tuple[list[RunResult], dict[str, object]]:
    """Run specs in parallel; the results.json document without its summary yet."""
    out.mkdir(parents=True, exist_ok=True)
    start = time.monotonic()
    results = run_all(specs, jobs, name)
    doc = {
        "protocol": name,
        **fields,
        "wall_s": time.monotonic() - start,
        "runs": [_run_record(r) for r in results],
    }
    return results, doc


def _write(out: Path, doc: dict[str, object], header: str, rows: list[str]) -> None:
    """results.json and a Markdown table (results.md, also printed)."""
    (out / "results.json").write_text(json.dumps(doc, indent=1) + "\n")
    columns = header.count("|") - 1
    table = "\n".join([header, "|---" * columns + "|", *rows])
    (out / "results.md").write_text(table + "\n")
    print(table)


def run_paper(
    out: Path, seed: int, jobs: int | None, model_path: str, runs: int = paper.RUNS_PER_START
) -> dict[str, object]:
    specs = paper.paper_specs(seed, model_path, runs)
    results, doc = _run_protocol(
        "paper", out, specs, jobs, seed=seed, model_path=model_path or "default"
    )
    summary = doc["summary"] = paper.summarise(results)
    for i, start_deg in enumerate(paper.PAPER_STARTS_DEG):
        plots.fig7(results, start_deg, out / f"fig7_start{i}.png")
        plots.fig8(results, start_deg, out / f"fig8_start{i}.png")
    rows = [
        f"| {plots.LABELS[network]} | {s['runs']} | {s['levelled_within_20_s']} | {plots.fmt(s['mean_settle_s'])} | "
        f"{plots.fmt(s['max_settle_s'])} | {plots.fmt(s['mean_std_deg'], 4)} | {plots.fmt(s['mean_travel_floor_s'])} |"
        for network, s in summary.items()
    ]
    _write(
        out,
        doc,
        "| network | runs | levelled in 20 s | mean settle (s) | max settle (s) | mean STD (deg) | travel floor (s) |",
        rows,
    )
    return doc


def run_sweep(out: Path, n: int, seed: int, jobs: int | None, model_path: str) -> dict[str, object]:
    specs = sweep.sweep_specs(n, seed, model_path)
    results, doc = _run_protocol(
        "sweep", out, specs, jobs, seed=seed, payloads=n, model_path=model_path or "default"
    )
    summary = doc["summary"] = sweep.summarise(results)
    plots.sweep_figure(results, out / "sweep_settling.png")
    rows = [
        f"| {plots.LABELS[controller]} | {s['runs']} | {100 * s['success_rate']:.0f} % | {plots.fmt(s['median_settle_s'])} | "
        f"{plots.fmt(s['p90_settle_s'])} | {plots.fmt(s['max_settle_s'])} | {plots.fmt(s['median_excess_over_floor_s'])} |"
        for controller, s in summary.items()
    ]
    _write(
        out,
        doc,
        "| controller | payloads | success in 20 s | median settle (s) | p90 (s) | max (s) | median excess over floor (s) |",
        rows,
    )
    return doc


def run_noise(out: Path, seed: int, jobs: int | None, model_path: str) -> dict[str, object]:
    specs = noise.noise_specs(seed, model_path)
    results, doc = _run_protocol(
        "noise", out, specs, jobs, seed=seed, model_path=model_path or "default"
    )
    summary = doc["summary"] = noise.summarise(results)
    rows = [
        f"| {row['noise_std_deg']} | {plots.LABELS[row['network']]} | {row['levelled_within_20_s']} of {row['runs']} | "
        f"{row['mean_std_deg']:.4f} | {row['mean_abs_tilt_after_10_s_deg']:.4f} |"
        for row in summary
    ]
    _write(
        out,
        doc,
        "| sensor noise (deg) | network | levelled in 20 s | across-run STD (deg) | mean abs tilt after 10 s (deg) |",
        rows,
    )
    return doc


def run_training_noise(out: Path, seed: int, jobs: int | None) -> dict[str, object]:
    models = training_noise.train_models(out, seed, jobs)
    results, doc = _run_protocol(
        "training-noise", out, training_noise.specs(models, seed), jobs, seed=seed, models=models
    )
    summary = doc["summary"] = training_noise.summarise(models, results)
    rows = [
        f"| {row['tolerance_deg'][0]}-{row['tolerance_deg'][1]} | {row['pair_noise_rms_mm']:.1f} | {plots.LABELS[row['network']]} | "
        f"{row['levelled_within_20_s']} of {row['runs']} | {plots.fmt(row['mean_settle_s'])} | {row['mean_std_deg']:.4f} | "
        f"{row['mean_abs_tilt_after_10_s_deg']:.4f} |"
        for row in summary
    ]
    _write(
        out,
        doc,
        "| operator tolerance (deg) | pair noise RMS (mm) | network | levelled in 20 s | mean settle (s) | across-run STD (deg) | mean abs tilt after 10 s (deg) |",
        rows,
    )
    return doc


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="leveling-experiment", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    helps = {
        "paper": "the paper's protocol: 4 starts x 5 runs, T2FNN and T1FNN (Figs 7-8)",
        "sweep": "random payloads and noise, T2FNN, T1FNN and a PI baseline",
        "noise": "sensor noise beyond the inclinometer's spec",
        "training-noise": "models trained from sloppier simulated operators",
    }
    for name, text in helps.items():
        p = sub.add_parser(name, help=text)
        p.add_argument("--out", type=Path, required=True, help="output directory")
        p.add_argument("--seed", type=int, default=1)
        p.add_argument("--jobs", type=int, default=None, help="processes (default: all cores)")
        if name != "training-noise":
            p.add_argument("--model", default="", help="model file (default: the shipped model)")
        if name == "sweep":
            p.add_argument("--payloads", type=int, default=100)
        else:
            p.add_argument(
                "--runs", type=int, default=paper.RUNS_PER_START, help="runs per start (paper: 5)"
            )
    report = sub.add_parser("report", help="write docs/results.md from the outputs above")
    report.add_argument("--paper", type=Path, required=True)
    report.add_argument("--sweep", type=Path, required=True)
    report.add_argument("--noise", type=Path, default=None, help="output of `noise` (optional)")
    report.add_argument(
        "--training-noise", type=Path, default=None, help="output of `training-noise` (optional)"
    )
    report.add_argument("--out", type=Path, default=Path("docs/results.md"))
    args = parser.parse_args(argv)
    try:
        if args.command == "paper":
            if args.runs < 2:
                parser.error("--runs must be at least 2 (the STD needs two runs)")
            run_paper(args.out, args.seed, args.jobs, args.model, args.runs)
        elif args.command == "training-noise":
            run_training_noise(args.out, args.seed, args.jobs)
        elif args.command == "noise":
            run_noise(args.out, args.seed, args.jobs, args.model)
        elif args.command == "sweep":
            if args.payloads < 1:
                parser.error("--payloads must be at least 1")
            run_sweep(args.out, args.payloads, args.seed, args.jobs, args.model)
        else:
            from .report import write_report

            write_report(args.paper, args.sweep, args.out, args.noise, args.training_noise)
    except (ModelFileError, OSError, ValueError) as error:
        print(f"leveling-experiment: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    return 0
