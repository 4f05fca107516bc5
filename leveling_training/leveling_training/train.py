"""t2fnn-train: learn the T2FNN inverse model from a recorded manual-adjustment session.

    t2fnn-train BAG --out DIR [--forgetting 0.9] [--p0 100] [--eq16 printed] [--passes 1]
                [--spread-sigmas 1] [--network-preset paper]

Extracts the experiential (theta, u) pairs from the bag's angle and joint-state topics
(leveling_training.pairs), trains the consequent interval weights as
t2fnn_core.train_ilse does (interval centres by the paper's ILSE, Section 2.3: w0 = 0,
P0 = p0 I, lambda; half-widths from the data's residual spread; the paper's antecedents),
and writes into DIR:

    model.json                     the trained network (t2fnn_core model file)
    rmse.png                       RMSE over the data set as training proceeds (Fig 5)
    weight_rule4.png               the trajectory of [w_x^4 lower, upper] (Fig 6)
    rule_table_ux.md/.csv, _uy     the rule tables in the layout of Tables 1 and 2
    pairs.csv                      the pairs trained on, in order
    summary.json                   pairs used and rejected, RMSE, interval widths, timings

A bag that cannot give a model (missing, corrupt, a topic missing, too few pairs) is one
line on stderr and exit code 1.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, get_args

import numpy as np

from leveling_common.interface import INCLINATION, JOINT_STATES, resolve
from t2fnn_core import IT2FNN, IlseResult, paper_model, train_ilse
from t2fnn_core.tables import rule_table_csv, rule_table_markdown
from t2fnn_core.training import Eq16

from .pairs import Extraction, extract_pairs, read_bag_series, write_pairs_csv

PRESETS = {"paper": paper_model}
# The paper's Fig 6 shows "w_x^4". Rules are numbered k = i * 5 + j (theta_x set i, theta_y
# set j, RuleGrid order); we read the paper's 1-based rule 4 as k = 3: theta_x NB, theta_y PS.
FIG6_RULE = 3
PAPER_START_ANGLES_DEG = ((5.8, 2.7), (-5.6, -2.6), (5.0, 5.0), (-5.0, -5.0))
# A rule whose width saw less firing than this many samples' worth is not determined by the data.
SUPPORT_MIN = 3.0


class TrainingError(ValueError):
    """The bag gives no usable training set; the message says why."""


@dataclass(frozen=True)
class TrainOptions:
    """ILSE settings (the paper's by default) and where the data come from."""

    forgetting: float = 0.9
    p0: float = 100.0
    eq16: Eq16 = "printed"
    passes: int = 1
    spread_sigmas: float = 1.0
    network_preset: str = "paper"
    rmse_every: int = 5
    min_pairs: int = 25
    angle_topic: str = resolve(INCLINATION)
    joint_topic: str = resolve(JOINT_STATES)


def train_from_bag(bag: Path, out: Path, options: TrainOptions) -> dict[str, Any]:
    """Extract the pairs of ``bag``, train, write every output into ``out``; returns the summary.

    Raises:
        BagError: the bag cannot be read.
        PairsError, TrainingError: it holds no usable training set.
        OSError: ``out`` cannot be written.
    """
    started = time.perf_counter()
    extraction = extract_pairs(*read_bag_series(bag, options.angle_topic, options.joint_topic))
    n = len(extraction.pairs)
    if n < options.min_pairs:
        raise TrainingError(
            f"{bag}: only {n} usable pairs, need at least {options.min_pairs} "
            f"(rejected: {_reasons(extraction)})"
        )
    extracted = time.perf_counter()
    result = train_ilse(
        PRESETS[options.network_preset](),
        extraction.theta_deg,
        extraction.u_mm,
        forgetting=options.forgetting,
        p0=options.p0,
        eq16=options.eq16,
        passes=options.passes,
        rmse_every=options.rmse_every,
        spread_sigmas=options.spread_sigmas,
        theta_end_deg=extraction.theta_end_deg,
    )
    trained = time.perf_counter()
    data = {"bag": str(bag), "pairs": n, "rejected": extraction.rejected}
    model = result.model.with_weights(
        result.model.weights_lower, result.model.weights_upper, data=data
    )
    summary = {
        "bag": str(bag),
        "network_preset": options.network_preset,
        "forgetting": options.forgetting,
        "p0": options.p0,
        "eq16": options.eq16,
        "passes": options.passes,
        "spread_sigmas": options.spread_sigmas,
        "pairs_used": n,
        "pairs_rejected": extraction.rejected_total,
        "rejected_by_reason": extraction.rejected,
        "initial_rmse_mm": float(result.rmse_history[0]),
        "final_rmse_mm": float(result.rmse_history[-1]),
        "intervals": interval_stats(result, extraction.theta_deg, extraction.u_mm),
        "covariance_repairs": result.covariance_repairs,
        "extraction_time_s": round(extracted - started, 3),
        "training_time_s": round(trained - extracted, 3),
        "at_paper_start_angles": _predictions(model),
    }
    write_outputs(out, model, result, extraction, summary)
    return summary


def interval_stats(result: IlseResult, theta_deg: np.ndarray, u_mm: np.ndarray) -> dict[str, Any]:
    """What the interval weights of a training came to, in mm (docs/core.md, "Widths").

    Inverted: lower > upper, in the final model and at any step of training. Collapsed:
    lower == upper (within 1e-9 mm); "where excited" counts those of rules whose widths saw
    at least ``SUPPORT_MIN`` samples' worth of firing (``rule_support``); rules below it are
    listed, since the data hardly determine their widths. The output interval is the
    type-reduced [u_lower, u_upper] at the training inputs; the part of its width that the
    antecedents' uncertain sigmas alone give (every weight at its midpoint) is beside it.
    """
    model = result.model
    width = model.weights_upper - model.weights_lower  # (M, n_out)
    support = result.rule_support
    collapsed = width <= 1e-9
    lower, upper = model.predict_interval(theta_deg)
    mid = 0.5 * (model.weights_lower + model.weights_upper)
    fou_lower, fou_upper = model.with_weights(mid, mid).predict_interval(theta_deg)
    rules, outputs = np.nonzero(support < SUPPORT_MIN)
    thin = [[int(k), model.output_names[z]] for k, z in zip(rules, outputs, strict=True)]
    return {
        "inverted": int((width < 0).sum()),
        "inverted_during_training": int(
            (result.weight_history_lower > result.weight_history_upper).any(axis=0).sum()
        ),
        "collapsed": int(collapsed.sum()),
        "collapsed_where_excited": int((collapsed & (support >= SUPPORT_MIN)).sum()),
        "of": int(width.size),
        "median_width_mm": round(float(np.median(width)), 3),
        "max_width_mm": round(float(width.max()), 3),
        "min_width_mm": round(float(width.min()), 3),
        "median_output_width_mm": round(float(np.median(upper - lower)), 3),
        "median_output_width_from_antecedents_mm": round(
            float(np.median(fou_upper - fou_lower)), 3
        ),
        "median_abs_u_mm": round(float(np.median(np.abs(u_mm))), 3),
        "pairs_inside_output_interval": round(float(np.mean((u_mm >= lower) & (u_mm <= upper))), 3),
        "min_rule_support": round(float(support.min()), 2),
        "rules_with_little_data": thin,
    }


def _reasons(extraction: Extraction) -> str:
    counts = [f"{k} {v}" for k, v in extraction.rejected.items() if v]
    return ", ".join(counts) or "none"


def _predictions(model: IT2FNN) -> list[dict[str, Any]]:
    """The trained output and its interval at the paper's four initial angles."""
    theta = np.array(PAPER_START_ANGLES_DEG)
    u, (lo, hi) = model.predict(theta), model.predict_interval(theta)
    return [
        {
            "theta_deg": list(t),
            "u_mm": [round(float(v), 3) for v in u[k]],
            "u_interval_mm": [
                [round(float(lo[k, z]), 3), round(float(hi[k, z]), 3)] for z in (0, 1)
            ],
        }
        for k, t in enumerate(PAPER_START_ANGLES_DEG)
    ]


def write_outputs(
    out: Path, model: IT2FNN, result: IlseResult, extraction: Extraction, summary: dict
) -> None:
    """Write the model, figures, tables, pairs and summary into ``out`` (created if needed)."""
    out.mkdir(parents=True, exist_ok=True)
    model.save(out / "model.json")
    write_rule_tables(model, out / "rule_table_ux", out / "rule_table_uy", summary["bag"])
    write_pairs_csv(out / "pairs.csv", extraction)
    plot_rmse(result, out / "rmse.png")
    plot_weight(result, FIG6_RULE, out / "weight_rule4.png")
    (out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")


def write_rule_tables(model: IT2FNN, ux_stem: Path, uy_stem: Path, source: str) -> None:
    """``<stem>.md`` and ``<stem>.csv`` for u_x (Table 1 layout) and u_y (Table 2)."""
    for output, stem in enumerate((ux_stem, uy_stem)):
        name = model.output_names[output]
        title = f"Rule table for {name} (mm), centres by ILSE, widths from the residual spread, on {source}\n\n"
        stem.with_suffix(".md").write_text(title + rule_table_markdown(model, output))
        stem.with_suffix(".csv").write_text(rule_table_csv(model, output))


def plot_rmse(result: IlseResult, path: Path) -> None:
    """Fig 5: RMSE = sqrt((E_x + E_y) / N) over the whole data set vs samples processed."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 3.5), layout="constrained")
    ax = fig.subplots()
    ax.plot(result.rmse_samples, result.rmse_history, marker=".", lw=1)
    ax.set(xlabel="training samples", ylabel="RMSE (mm)", yscale="log")
    ax.set_title("RMSE in training (cf. paper Fig 5)")
    ax.grid(alpha=0.3)
    fig.savefig(path, dpi=110)


def plot_weight(result: IlseResult, rule: int, path: Path) -> None:
    """Fig 6: the interval weight [w_x lower, upper] of one rule after every sample."""
    from matplotlib.figure import Figure

    lower, upper = result.weight_history_lower[:, rule, 0], result.weight_history_upper[:, rule, 0]
    steps = np.arange(len(lower))
    every = max(1, len(lower) // 40)  # markers as in the paper, not on every sample
    fig = Figure(figsize=(6, 3.5), layout="constrained")
    ax = fig.subplots()
    ax.plot(steps, lower, "v-", markevery=every, ms=4, lw=1, label="lower $w_x^4$")
    ax.plot(steps, upper, "D-", markevery=every, ms=3, lw=1, mfc="none", label="upper $w_x^4$")
    ax.set(xlabel="training samples", ylabel="weight (mm)")
    ax.set_title(r"Rule 4 ($\theta_x$ NB, $\theta_y$ PS): training of $w_x^4$ (cf. Fig 6)")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> int:
    """The t2fnn-train command."""
    from leveling_bag.errors import BagError

    parser = argparse.ArgumentParser(prog="t2fnn-train", description=__doc__.split("\n")[0])
    parser.add_argument("bag", type=Path, help="bag directory or .mcap file")
    parser.add_argument("--out", type=Path, required=True, help="output directory")
    parser.add_argument("--forgetting", type=float, default=TrainOptions.forgetting)
    parser.add_argument("--p0", type=float, default=TrainOptions.p0, help="P0 = p0 * I")
    parser.add_argument(
        "--eq16",
        choices=get_args(Eq16),
        default=TrainOptions.eq16,
        help="eq 16 as printed (no 1/lambda) or with exponential forgetting",
    )
    parser.add_argument("--passes", type=int, default=TrainOptions.passes)
    parser.add_argument(
        "--spread-sigmas",
        type=float,
        default=TrainOptions.spread_sigmas,
        help="interval half-width in residual standard deviations",
    )
    parser.add_argument("--network-preset", choices=sorted(PRESETS), default="paper")
    parser.add_argument("--min-pairs", type=int, default=TrainOptions.min_pairs)
    parser.add_argument("--angle-topic", default=TrainOptions.angle_topic)
    parser.add_argument("--joint-topic", default=TrainOptions.joint_topic)
    args = parser.parse_args(argv)
    options = TrainOptions(
        forgetting=args.forgetting,
        p0=args.p0,
        eq16=args.eq16,
        passes=args.passes,
        spread_sigmas=args.spread_sigmas,
        network_preset=args.network_preset,
        min_pairs=args.min_pairs,
        angle_topic=args.angle_topic,
        joint_topic=args.joint_topic,
    )
    try:
        summary = train_from_bag(args.bag, args.out, options)
    except (BagError, ValueError, OSError) as exc:  # PairsError, TrainingError are ValueErrors
        print(f"t2fnn-train: error: {exc}", file=sys.stderr)
        return 1
    iv = summary["intervals"]
    print(
        f"t2fnn-train: {summary['pairs_used']} pairs ({summary['pairs_rejected']} rejected), "
        f"RMSE {summary['initial_rmse_mm']:.2f} -> {summary['final_rmse_mm']:.2f} mm; "
        f"intervals: {iv['inverted']} inverted, {iv['collapsed']} of {iv['of']} collapsed, "
        f"width median {iv['median_width_mm']:.1f} max {iv['max_width_mm']:.1f} mm, "
        f"output interval median {iv['median_output_width_mm']:.1f} mm "
        f"(median |u| {iv['median_abs_u_mm']:.1f} mm); wrote {args.out}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
