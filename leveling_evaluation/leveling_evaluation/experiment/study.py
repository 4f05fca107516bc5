"""`leveling-experiment study`: paired T2FNN/T1FNN episodes per condition, with intervals.

Each condition's pairs are cut into batches of `batch_pairs` pairs, one `simulate` call
each, sent to local processes or to the workers of a Dask distributed cluster
(`--scheduler`); results come back in order, a condition is summarised as soon as its
batches are in, and its record is written at once (DIR/conditions/<slug>-<key>.json, the
key a hash of everything that decides its numbers), then DIR/results.json and results.md
are rewritten from the records. A rerun with the same DIR skips every condition whose
record exists, so an interrupted study resumes, and a spec that gains levels runs only
those. Models of the training-data factor are trained once and cached in DIR/models.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from leveling_evaluation import episodes
from leveling_evaluation.episodes import BatchResult, EpisodeSpec

from . import stats
from .plots import fmt_ci, study_figure
from .runs import progress
from .study_spec import (
    BOOTSTRAP_STREAM,
    NOMINAL,
    PROTOCOL_STREAM,
    TRAINING_FIELD,
    Condition,
    StudySpec,
    code_fingerprint,
    default_value,
    pair_specs,
    seed_sequence,
    training_seed,
)
from .training_noise import train_operator_model

Simulate = Callable[[Sequence[EpisodeSpec]], BatchResult]
SUCCESS_S = 20.0  # the paper's requirement: level within 20 s
PROTOCOL_RUNS = 5  # runs per start in the paper's protocol
NETWORKS = ("t2fnn", "t1fnn")


class _Deferred:
    """An in-process task run when its result is asked for (the --jobs 1 path)."""

    def __init__(self, fn: Callable[..., Any], args: tuple[Any, ...]) -> None:
        self._fn, self._args = fn, args

    def result(self) -> Any:
        return self._fn(*self._args)

    def cancel(self) -> bool:
        return True


class _InProcess:
    def submit(self, fn: Callable[..., Any], *args: Any) -> _Deferred:
        return _Deferred(fn, args)


@contextmanager
def executor(jobs: int | None, scheduler: str | None) -> Iterator[Any]:
    """Where batches run: a Dask cluster's workers, local processes, or this process.
    Each has submit(fn, *args) -> a future with result() and cancel()."""
    if scheduler:
        from distributed import Client

        with Client(scheduler, timeout="30s", set_as_default=False) as client:
            yield client.get_executor()
        return
    jobs = jobs or os.cpu_count() or 1
    if jobs == 1:
        yield _InProcess()
        return
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        yield pool


def _finite(value: Any) -> Any:
    """JSON without NaN or inf: non-finite numbers become null, recursively."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value


def write_json(path: Path, doc: object) -> None:
    """Write atomically: a reader (or a resume after a kill) never sees half a file."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(_finite(doc), indent=1, allow_nan=False) + "\n")
    os.replace(tmp, path)


def protocol_spread(
    true_t2: np.ndarray, true_t1: np.ndarray, strata: np.ndarray, repeats: int, rng
) -> dict[str, object] | None:
    """How the paper's 5-run protocol varies: the T2/T1 STD ratio of `repeats` protocols,
    each taking 5 pairs per start without replacement from this condition's pairs (None
    with fewer than 20 pairs per start)."""
    rows = stats.strata_indices(strata)
    if min(r.size for r in rows) < 4 * PROTOCOL_RUNS:  # fewer: the draws overlap too much to tell
        return None
    sums = np.zeros((2, repeats))
    for r in rows:
        pick = r[np.argsort(rng.random((repeats, r.size)), axis=1)[:, :PROTOCOL_RUNS]]
        for k, x in enumerate((true_t2, true_t1)):
            sums[k] += x[pick].std(axis=1, ddof=1).mean(axis=(1, 2))
    ratios = stats.ratio(sums[0], sums[1])
    lo, median, hi = np.nanpercentile(ratios, [2.5, 50.0, 97.5])
    return {
        "runs_per_start": PROTOCOL_RUNS,
        "starts": len(rows),
        "repeats": repeats,
        "ratio_median": float(median),
        "ratio_range95": [float(lo), float(hi)],
        "ratio_sd": float(np.nanstd(ratios, ddof=1)),
        "share_below_1": float(np.mean(ratios < 1.0)),
    }


def summarise(
    condition: Condition, result: BatchResult, spec: StudySpec, seed: int
) -> dict[str, object]:
    """The record of one condition from its 2N episodes, T2FNN and T1FNN alternating."""
    n = spec.episodes
    if result.true_deg.shape[0] != 2 * n:
        raise ValueError(f"expected {2 * n} episodes, got {result.true_deg.shape[0]}")
    true = {"t2fnn": result.true_deg[0::2], "t1fnn": result.true_deg[1::2]}
    final = {"t2fnn": result.final_true_deg[0::2], "t1fnn": result.final_true_deg[1::2]}
    capped = np.minimum(result.settle_s, spec.duration_s)  # never settled: the episode length
    settle = {"t2fnn": capped[0::2], "t1fnn": capped[1::2]}
    ok = {"t2fnn": result.settle_s[0::2] <= SUCCESS_S, "t1fnn": result.settle_s[1::2] <= SUCCESS_S}
    strata = np.arange(n) % len(spec.starts_deg)
    boot = stats.resample(
        strata,
        spec.bootstrap,
        np.random.default_rng(seed_sequence(seed, condition, BOOTSTRAP_STREAM)),
    )

    def spread_with_ci(
        x: dict[str, np.ndarray],
    ) -> tuple[stats.Interval, dict[str, stats.Interval]]:
        est = {net: stats.spread(x[net], strata) for net in NETWORKS}
        reps = {net: stats.boot_spread(x[net], boot) for net in NETWORKS}
        per_net = {net: stats.interval(est[net], reps[net]) for net in NETWORKS}
        ratio = stats.interval(
            stats.scalar_ratio(est["t2fnn"], est["t1fnn"]),
            stats.ratio(reps["t2fnn"], reps["t1fnn"]),
        )
        return ratio, per_net

    std_ratio, std_deg = spread_with_ci(true)
    final_ratio, final_deg = spread_with_ci(final)
    diff = settle["t2fnn"] - settle["t1fnn"]
    ok_diff = ok["t2fnn"].astype(float) - ok["t1fnn"].astype(float)
    successes = {net: int(ok[net].sum()) for net in NETWORKS}
    protocol_rng = np.random.default_rng(seed_sequence(seed, condition, PROTOCOL_STREAM))
    return {
        "factor": condition.factor,
        "field": condition.field,
        "level": condition.label
        if isinstance(condition.level, tuple | type(None))
        else condition.level,
        "level_value": list(condition.level)
        if isinstance(condition.level, tuple)
        else condition.level,
        "n_pairs": n,
        "starts": len(spec.starts_deg),
        "std_ratio": std_ratio,
        "verdict": stats.verdict(std_ratio["ci95"]),
        "std_deg": std_deg,
        "settle_diff_s": stats.interval(float(diff.mean()), stats.boot_mean(diff, boot)),
        "settle_s": {
            net: stats.interval(float(settle[net].mean()), stats.boot_mean(settle[net], boot))
            for net in NETWORKS
        },
        "success": {net: successes[net] / n for net in NETWORKS},
        "successes": successes,
        "success_ci95": {net: list(stats.wilson_interval(successes[net], n)) for net in NETWORKS},
        "success_diff": stats.interval(float(ok_diff.mean()), stats.boot_mean(ok_diff, boot)),
        "final_spread_deg": {**final_deg, "ratio": final_ratio},
        "protocol_5run": protocol_spread(
            true["t2fnn"], true["t1fnn"], strata, spec.protocol_repeats, protocol_rng
        ),
    }


def concat_results(parts: list[BatchResult]) -> BatchResult:
    """One condition's batches as one result, in order."""
    for p in parts[1:]:
        if not np.array_equal(p.t_s, parts[0].t_s):
            raise ValueError("batches of one condition came back with different sample times")
    rows = {
        f.name: np.concatenate([getattr(p, f.name) for p in parts])
        for f in dataclasses.fields(BatchResult)
        if f.name != "t_s"
    }
    return BatchResult(t_s=parts[0].t_s, **rows)


def _model_file(out: Path, spec: StudySpec, seed: int, condition: Condition) -> Path:
    key = hashlib.sha256(
        json.dumps(
            [
                seed,
                condition.label,
                spec.training_adjustments,
                spec.training_stretch_adjustments,
                code_fingerprint(),
            ]
        ).encode()
    ).hexdigest()[:12]
    return out / "models" / f"operator_{condition.label}-{key}.json"


def _train_models(
    pool: Any, out: Path, spec: StudySpec, seed: int, conditions: list[Condition], todo: list
) -> dict[str, dict[str, object]]:
    """Model info per training level: read from DIR/models, else trained in the pool if a
    condition still to run needs it."""
    (out / "models").mkdir(parents=True, exist_ok=True)
    info, futures = {}, {}
    for c in conditions:
        path = _model_file(out, spec, seed, c)
        sidecar = path.with_suffix(".info.json")
        if sidecar.exists():
            info[c.label] = json.loads(sidecar.read_text())
        elif c in todo:
            job = (
                train_operator_model,
                c.level,
                training_seed(seed, c),
                str(path),
                spec.training_adjustments,
                spec.training_stretch_adjustments,
            )
            futures[c.label] = (sidecar, pool.submit(*job))
    start = time.monotonic()
    for done, (label, (sidecar, future)) in enumerate(futures.items(), 1):
        info[label] = future.result()
        write_json(sidecar, info[label])
        progress("training", done, len(futures), start)
    return info


def submit_pairs(
    pool: Any, simulate: Simulate, spec: StudySpec, c: Condition, seed: int, model_path: str
) -> list[Any]:
    """The futures of a condition's pairs, in batches of ``batch_pairs``, run by the model
    at ``model_path`` where the condition's episodes use one ("": the shipped model)."""
    pairs = [pair_specs(spec, c, seed, i, model_path) for i in range(spec.episodes)]
    return [
        pool.submit(simulate, [e for pair in pairs[a : a + spec.batch_pairs] for e in pair])
        for a in range(0, spec.episodes, spec.batch_pairs)
    ]


def run_study(
    out: Path,
    spec: StudySpec,
    seed: int = 1,
    jobs: int | None = None,
    scheduler: str | None = None,
    simulate: Simulate | None = None,
) -> dict[str, object]:
    """Run every condition not yet in DIR; returns the results.json document."""
    if seed < 0:
        raise ValueError(f"--seed must be >= 0, got {seed}")
    simulate = simulate or episodes.simulate
    out = out.resolve()
    (out / "conditions").mkdir(parents=True, exist_ok=True)
    conditions = spec.conditions()
    files = {
        c.slug: out / "conditions" / f"{c.slug}-{spec.condition_key(c, seed)}.json"
        for c in conditions
    }
    todo = [c for c in conditions if not files[c.slug].exists()]
    training = [c for c in conditions if c.field == TRAINING_FIELD]
    total = 2 * spec.episodes * len(todo)
    began_run = time.monotonic()
    with executor(jobs, scheduler) as pool:
        models = _train_models(pool, out, spec, seed, training, todo)
        futures = {
            c.slug: submit_pairs(
                pool,
                simulate,
                spec,
                c,
                seed,
                str(_model_file(out, spec, seed, c)) if c in training else "",
            )
            for c in todo
        }
        start, done = time.monotonic(), 0
        try:
            for c in todo:
                parts = []
                for future in futures[c.slug]:
                    parts.append(future.result())
                    done += parts[-1].settle_s.size
                    progress("study", done, total, start)
                began = time.monotonic()
                record = summarise(c, concat_results(parts), spec, seed)
                write_json(
                    files[c.slug], {"condition": record, "summary_s": time.monotonic() - began}
                )
                write_results(out, spec, seed, conditions, files, models)
        except BaseException:
            for pending in futures.values():
                for future in pending:
                    future.cancel()
            raise
    run = {
        "episodes": total,
        "wall_s": time.monotonic() - began_run,
        "where": scheduler or f"{jobs or os.cpu_count()} local processes",
    }
    doc = write_results(out, spec, seed, conditions, files, models, run)
    study_figure(doc, out / "std_ratio.png")
    return doc


def write_results(
    out: Path,
    spec: StudySpec,
    seed: int,
    conditions: list[Condition],
    files: dict[str, Path],
    models: dict[str, dict[str, object]],
    last_run: dict[str, object] | None = None,
) -> dict[str, object]:
    """DIR/results.json and DIR/results.md from the condition records written so far;
    `last_run`: episodes simulated and wall time of the run that just ended (training
    included), for throughput, outside the conditions."""
    finished = [
        json.loads(files[c.slug].read_text())["condition"]
        for c in conditions
        if files[c.slug].exists()
    ]
    factors = []
    for f in spec.factors:
        if f.levels:
            default = "shipped model" if f.field == TRAINING_FIELD else default_value(f.field, spec)
            factors.append({"name": f.name, "field": f.field, "unit": f.unit, "default": default})
    doc = {
        "seed": seed,
        "engine": spec.engine,
        "episodes": spec.episodes,
        "duration_s": spec.duration_s,
        "bootstrap": spec.bootstrap,
        "complete": len(finished) == len(conditions),
        "n_conditions": len(conditions),
        "episodes_total": 2 * spec.episodes * len(conditions),
        "factors": factors,
        "pending_factors": [{"name": f.name, "field": f.field} for f in spec.pending],
        "models": [models[k] for k in sorted(models)],
        "spec": spec.to_json(),
        "last_run": last_run,
        "conditions": finished,
    }
    write_json(out / "results.json", doc)
    (out / "results.md").write_text("\n".join(markdown_table(doc)) + "\n")
    return json.loads((out / "results.json").read_text())


def markdown_table(doc: dict) -> list[str]:
    """One row per condition: every T2-versus-T1 number with its 95 % interval and N."""
    lines = [
        "| factor | level | pairs | STD ratio T2/T1 [95 % CI] | verdict | settling T2 - T1 (s) [95 % CI] | "
        "levelled in 20 s, T2FNN [Wilson 95 %] | T1FNN | final-tilt spread T2/T1 [95 % CI] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for c in doc["conditions"]:
        success = []
        for net in NETWORKS:
            lo, hi = c["success_ci95"][net]
            success.append(f"{100 * c['success'][net]:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}]")
        level = c["level"] if c["factor"] != NOMINAL else "all at default"
        lines.append(
            f"| {c['factor']} | {level} | {c['n_pairs']} | {fmt_ci(c['std_ratio'], 3)} | {c['verdict']} | "
            f"{fmt_ci(c['settle_diff_s'], 3)} | {success[0]} | {success[1]} | {fmt_ci(c['final_spread_deg']['ratio'], 3)} |"
        )
    return lines
