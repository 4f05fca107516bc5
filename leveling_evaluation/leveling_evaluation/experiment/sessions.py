"""`leveling-experiment sessions`: how much a training-data verdict depends on the session.

The study trains one model per operator tolerance, so its interval covers the episodes of
that model, not the variation from one simulated session to the next (docs/study.md). Here
each tolerance level of a spec gets K models, each trained from a session of its own, and
each model runs the study's pairs of that level (the same payloads, starts, noise): the
spread of the K ratios is the session-to-session variation the study's interval leaves
out, and their mean with a Student t interval over the sessions says how a model trained
at that tolerance compares, whichever session it came from. Session 0 is the study's own
(the same seed), so its row is the study's record.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import cast

import numpy as np

from leveling_evaluation import episodes

from . import stats
from .plots import fmt_ci
from .study import concat_results, executor, submit_pairs, summarise, write_json
from .study_spec import TRAINING_FIELD, StudySpec, training_seed
from .training_noise import train_operator_model


def run_sessions(
    out: Path, spec: StudySpec, sessions: int, seed: int = 1, jobs: int | None = None
) -> dict[str, object]:
    """K = ``sessions`` models per training level, each on the level's pairs; writes
    DIR/results.json and DIR/results.md and returns the document.

    Raises:
        ValueError: not 2 to 11 sessions, or the spec has no training-data levels.
    """
    # Checked before any training: the t interval over the sessions takes this many.
    most = stats.T_INTERVAL_MAX_VALUES
    if not 2 <= sessions <= most:
        raise ValueError(f"--sessions must be 2 to {most} (a t interval over them), got {sessions}")
    levels = [c for c in spec.conditions() if c.field == TRAINING_FIELD]
    if not levels:
        raise ValueError(f"the spec has no {TRAINING_FIELD} levels")
    (out / "models").mkdir(parents=True, exist_ok=True)
    began = time.monotonic()
    keys = [(c, k) for c in levels for k in range(sessions)]
    with executor(jobs, None) as pool:
        paths = {
            (c.label, k): str(out / "models" / f"operator_{c.label}-{k}.json") for c, k in keys
        }
        trained = {
            (c.label, k): pool.submit(
                train_operator_model,
                c.level,
                training_seed(seed, c, k),
                paths[c.label, k],
                spec.training_adjustments,
                spec.training_stretch_adjustments,
            )
            for c, k in keys
        }
        models = {key: future.result() for key, future in trained.items()}
        runs = {
            (c.label, k): submit_pairs(pool, episodes.simulate, spec, c, seed, paths[c.label, k])
            for c, k in keys
        }
        records = {
            (c.label, k): summarise(
                c, concat_results([f.result() for f in runs[c.label, k]]), spec, seed
            )
            for c, k in keys
        }
    ratios = {key: cast(stats.Interval, r["std_ratio"])["estimate"] for key, r in records.items()}
    doc = {
        "seed": seed,
        "sessions": sessions,
        "pairs": spec.episodes,
        "training_adjustments": spec.training_adjustments,
        "training_stretch_adjustments": spec.training_stretch_adjustments,
        "levels": [
            {
                "level": c.label,
                "sessions": [
                    {"session": k, "model": models[c.label, k], **records[c.label, k]}
                    for k in range(sessions)
                ],
                # The expected ratio of a model trained at this tolerance, on these pairs.
                "across_sessions": stats.t_interval(
                    np.array([ratios[c.label, k] for k in range(sessions)])
                ),
            }
            for c in levels
        ],
        "last_run": {
            "wall_s": time.monotonic() - began,
            "where": f"{jobs or os.cpu_count()} local processes",
        },
    }
    write_json(out / "results.json", doc)
    (out / "results.md").write_text("\n".join(markdown_table(doc)) + "\n")
    return doc


def markdown_table(doc: dict) -> list[str]:
    """One row per session and level, then the spread of each level's ratios."""
    lines = [
        "| operator tolerance (deg) | session | training pairs | pair noise RMS (mm) "
        "| STD ratio T2/T1 [95 % CI] | verdict |",
        "|---|---|---|---|---|---|",
    ]
    spans = []
    for level in doc["levels"]:
        estimates = []
        for s in level["sessions"]:
            ratio = s["std_ratio"]
            estimates.append(ratio["estimate"])
            lines.append(
                f"| {level['level']} | {s['session']} | {s['model']['pairs']} "
                f"| {s['model']['pair_noise_rms_mm']:.1f} | {fmt_ci(ratio, 3)} | {s['verdict']} |"
            )
        across = level["across_sessions"]
        spans.append(
            f"- {level['level']} deg: {len(estimates)} sessions, ratios "
            f"{min(estimates):.3f} to {max(estimates):.3f}; their mean {fmt_ci(across, 3)}: "
            f"{stats.verdict(across['ci95'])}"
        )
    pairs = doc["pairs"]
    return [
        *lines,
        "",
        f"Each session's ratio over the same {pairs} pairs, and their mean with its 95 % "
        "Student t interval over the sessions (how a model trained at that tolerance "
        "compares, whichever session it came from):",
        *spans,
    ]
