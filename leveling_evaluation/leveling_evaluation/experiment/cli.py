"""leveling-experiment: the paper's protocol, a payload sweep and the powered study (no ROS).

`paper`, `sweep` and `study` each write DIR/results.json, a Markdown table and figures;
`report` turns them into docs/results.md. `study` sweeps every uncertainty factor with
paired episodes and 95 % intervals (docs/study.md), locally or on a Dask cluster;
`sessions` runs the training-data levels with several trained models each.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from cable_rig_sim.engines import ENGINES
from t2fnn_core import ModelFileError

from . import paper, plots, sweep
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
    out: Path,
    seed: int,
    jobs: int | None,
    model_path: str,
    runs: int = paper.RUNS_PER_START,
    engine: str = "native",
) -> dict[str, object]:
    specs = paper.paper_specs(seed, model_path, runs, engine)
    results, doc = _run_protocol(
        "paper", out, specs, jobs, seed=seed, model_path=model_path or "default", engine=engine
    )
    summary = doc["summary"] = paper.summarise(results)
    comp = doc["comparison"] = paper.comparison(results, seed)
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
    line = (
        f"T2FNN / T1FNN across-run STD over the first {comp['window_s']:g} s: "
        f"{plots.fmt_ci(comp['std_ratio'])} (95 % paired bootstrap, {comp['n_pairs']} pairs): "
        f"{comp['verdict']}"
    )
    with (out / "results.md").open("a") as table:
        table.write(f"\n{line}\n")
    print(line)
    return doc


def _percent(rate: object) -> str:
    """A success rate for the tables; None (no runs) reads "n/a"."""
    return f"{100 * rate:.0f} %" if isinstance(rate, float) else "n/a"


def run_sweep(
    out: Path, n: int, seed: int, jobs: int | None, model_path: str, engine: str = "native"
) -> dict[str, object]:
    specs = sweep.sweep_specs(n, seed, model_path, engine)
    results, doc = _run_protocol(
        "sweep",
        out,
        specs,
        jobs,
        seed=seed,
        payloads=n,
        model_path=model_path or "default",
        engine=engine,
    )
    summary = doc["summary"] = sweep.summarise(results)
    plots.sweep_figure(results, out / "sweep_settling.png")
    rows = [
        f"| {plots.LABELS[controller]} | {s['runs']} | {_percent(s['success_rate'])} | {plots.fmt(s['median_settle_s'])} | "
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


def run_spec_study(command: str, args: argparse.Namespace) -> dict[str, object]:
    """``study``, ``sessions`` or ``engine-gap`` on the spec of ``args``; prints its table."""
    from .engine_gap import run_engine_gap
    from .sessions import run_sessions
    from .study import run_study
    from .study_spec import load_spec

    spec = load_spec(args.spec, args.episodes, getattr(args, "engine", None))
    if command == "study":
        doc = run_study(args.out, spec, args.seed, args.jobs, args.scheduler)
    elif command == "sessions":
        doc = run_sessions(args.out, spec, args.sessions, args.seed, args.jobs)
    else:
        doc = run_engine_gap(args.out, spec, args.seed, args.jobs)
    print((args.out / "results.md").read_text(), end="")
    return doc


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="leveling-experiment", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    helps = {
        "paper": "the paper's protocol: 4 starts x 5 runs, T2FNN and T1FNN (Figs 7-8)",
        "sweep": "random payloads and noise, T2FNN, T1FNN and a PI baseline",
    }
    for name, text in helps.items():
        p = sub.add_parser(name, help=text)
        p.add_argument("--out", type=Path, required=True, help="output directory")
        p.add_argument("--seed", type=int, default=1)
        p.add_argument("--jobs", type=int, default=None, help="processes (default: all cores)")
        p.add_argument("--model", default="", help="model file (default: the shipped model)")
        p.add_argument("--engine", choices=ENGINES, default="native", help="the rig's engine")
        if name == "sweep":
            p.add_argument("--payloads", type=int, default=100)
        else:
            p.add_argument(
                "--runs", type=int, default=paper.RUNS_PER_START, help="runs per start (paper: 5)"
            )
    study = sub.add_parser(
        "study", help="every uncertainty factor, paired episodes, 95 %% intervals (docs/study.md)"
    )
    study.add_argument("--out", type=Path, required=True, help="output directory (resumed)")
    study.add_argument("--episodes", type=int, default=None, help="pairs per condition (1000)")
    study.add_argument("--seed", type=int, default=1)
    study.add_argument(
        "--jobs",
        type=int,
        default=None,
        help="local processes (default: all cores; not used with --scheduler)",
    )
    study.add_argument(
        "--scheduler", default=None, help="Dask scheduler address, e.g. tcp://host:8786"
    )
    study.add_argument("--spec", type=Path, default=None, help="YAML/JSON study spec")
    study.add_argument(
        "--engine", choices=ENGINES, default=None, help="the rig's engine (default: the spec's)"
    )
    sessions = sub.add_parser(
        "sessions",
        help="K models per training-data level, each from its own session, on the same pairs",
    )
    sessions.add_argument("--out", type=Path, required=True, help="output directory")
    sessions.add_argument("--sessions", type=int, default=5, help="sessions per level (5)")
    sessions.add_argument("--episodes", type=int, default=None, help="pairs per model (spec's)")
    sessions.add_argument("--seed", type=int, default=1)
    sessions.add_argument("--jobs", type=int, default=None, help="processes (default: all cores)")
    sessions.add_argument("--spec", type=Path, default=None, help="YAML/JSON study spec")
    gap = sub.add_parser(
        "engine-gap",
        help="the nominal pairs on both engines, with accelerometer or static sensing",
    )
    gap.add_argument("--out", type=Path, required=True, help="output directory")
    gap.add_argument("--episodes", type=int, default=None, help="pairs (spec's: 1000)")
    gap.add_argument("--seed", type=int, default=1)
    gap.add_argument("--jobs", type=int, default=None, help="processes (default: all cores)")
    gap.add_argument("--spec", type=Path, default=None, help="YAML/JSON study spec")
    report = sub.add_parser("report", help="write docs/results.md from the outputs above")
    report.add_argument("--paper", type=Path, required=True)
    report.add_argument("--sweep", type=Path, required=True)
    report.add_argument("--study", type=Path, default=None, help="output of `study` (optional)")
    report.add_argument(
        "--mujoco",
        type=Path,
        default=None,
        help="a folder with paper/, sweep/ and study/ run with --engine mujoco (optional)",
    )
    report.add_argument(
        "--sessions", type=Path, default=None, help="output of `sessions` (optional)"
    )
    report.add_argument("--out", type=Path, default=Path("docs/results.md"))
    args = parser.parse_args(argv)
    try:
        if args.command == "paper":
            if args.runs < 2:
                parser.error("--runs must be at least 2 (the STD needs two runs)")
            run_paper(args.out, args.seed, args.jobs, args.model, args.runs, args.engine)
        elif args.command in ("study", "sessions", "engine-gap"):
            if args.episodes is not None and args.episodes < 1:
                parser.error("--episodes must be at least 1")
            run_spec_study(args.command, args)
        elif args.command == "sweep":
            if args.payloads < 1:
                parser.error("--payloads must be at least 1")
            run_sweep(args.out, args.payloads, args.seed, args.jobs, args.model, args.engine)
        else:
            from .report import write_report

            write_report(args.paper, args.sweep, args.out, args.study, args.mujoco, args.sessions)
    except (ModelFileError, OSError, ValueError) as error:
        print(f"leveling-experiment: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    return 0
