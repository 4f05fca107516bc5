"""`leveling-experiment engine-gap`: where the two engines' nominal verdicts part, and why.

The study's nominal condition runs the same pairs (payloads, starts, noise and gust
streams: the pair draws do not depend on the engine) on both engines; their T2/T1 STD
ratios once differed by more than their intervals, which is how MuJoCo's accelerometer
was found to be read off the table's motion (docs/rig.md "Two engines"). Here those pairs
run on four plants, to locate such a difference:

- each engine as in the study, its inclinometers fed by its own accelerometer;
- each engine with its inclinometers fed the quasi-static specific force g up(theta) of
  the true tilt: what the sensor would read if none of the table's accelerations reached
  it (rocking, sway, the legs' bounce); the sensor model (low-pass, sampling, noise) and
  everything else stay.

If the engines' ratios still differ with static sensing, the difference lies in how the
table moves; if they then agree, it lies in what the accelerometer feels while it moves.
Every difference between plants carries a paired bootstrap interval: the same resampled
pairs serve every plant, as they serve both networks in the study.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any
from unittest import mock

import numpy as np

from cable_rig_sim.engines import make_batch
from cable_rig_sim.params import RigParams, diagonals
from leveling_evaluation import episodes
from leveling_evaluation.episodes import BatchResult, EpisodeSpec

from . import stats
from .plots import fmt_ci
from .study import concat_results, executor, submit_pairs, summarise, write_json
from .study_spec import BOOTSTRAP_STREAM, NOMINAL, StudySpec, seed_sequence

if TYPE_CHECKING:
    from cable_rig_sim.engines import Batch

SENSING = ("accelerometer", "static")
PLANTS = tuple(itertools.product(("native", "mujoco"), SENSING))


class StaticSensing:
    """A rig batch whose inclinometers feel g up(theta) of the true tilt, all else the batch's.

    up(theta) is the body-frame unit vector whose projections on the diagonals e1, e2 are
    sin(theta_y) and sin(theta_x) (the true tilt's definition, docs/rig.md), with a
    positive normal component: the specific force of a table at rest in that attitude.
    """

    def __init__(self, batch: Batch, params: Sequence[RigParams]) -> None:
        self.plant = batch  # the rig batch, whose accelerometers go unread
        self._axes = np.array([np.stack(diagonals(p)) for p in params])  # (N, 2, 3): e1, e2
        self._gravity = np.array([p.gravity_m_s2 for p in params])
        # The diagonals are not orthogonal: up's in-plane part from its two projections.
        self._inv_gram = np.linalg.inv(np.einsum("nai,nbi->nab", self._axes, self._axes))

    def __getattr__(self, name: str) -> Any:
        return getattr(self.plant, name)

    @property
    def specific_force_m_s2(self) -> np.ndarray:
        tilt = self.plant.true_tilt_rad
        sines = np.sin(tilt[:, ::-1])  # [up . e1, up . e2] = [sin theta_y, sin theta_x]
        coef = np.einsum("nij,nj->ni", self._inv_gram, sines)
        in_plane = np.einsum("na,nai->ni", coef, self._axes)
        up = in_plane.copy()
        up[:, 2] += np.sqrt(np.maximum(1.0 - np.sum(in_plane**2, axis=1), 0.0))
        force: np.ndarray = self._gravity[:, None] * up
        return force


def _static_batch(
    engine: str,
    params: Sequence[RigParams],
    seeds: Sequence[int],
    unit_backlash_mm: Sequence[float] | None = None,
) -> StaticSensing:
    return StaticSensing(make_batch(engine, params, seeds, unit_backlash_mm), params)


def simulate(specs: Sequence[EpisodeSpec], sensing: str) -> BatchResult:
    """`episodes.simulate` of ``specs``, the inclinometers fed as ``sensing`` says."""
    if sensing == "accelerometer":
        return episodes.simulate(specs)
    if sensing != "static":
        raise ValueError(f"sensing must be one of {', '.join(SENSING)}, got {sensing!r}")
    # The study's own loop, with the rig wrapped: one closed loop for every plant here.
    with mock.patch.object(episodes, "make_batch", _static_batch):
        return episodes.simulate(specs)


def _label(engine: str, sensing: str) -> str:
    return f"{engine}, {sensing}"


def run_engine_gap(
    out: Path, spec: StudySpec, seed: int = 1, jobs: int | None = None
) -> dict[str, object]:
    """The nominal condition's ``spec.episodes`` pairs on the four plants; writes
    DIR/results.json and DIR/results.md and returns the document."""
    out.mkdir(parents=True, exist_ok=True)
    nominal = spec.conditions()[0]
    assert nominal.factor == NOMINAL
    began = time.monotonic()
    with executor(jobs, None) as pool:
        futures = {  # the study's own batches of pairs, on each plant
            (engine, sensing): submit_pairs(
                pool,
                functools.partial(simulate, sensing=sensing),
                dataclasses.replace(spec, engine=engine),
                nominal,
                seed,
                "",
            )
            for engine, sensing in PLANTS
        }
        results = {
            plant: concat_results([f.result() for f in parts]) for plant, parts in futures.items()
        }
    doc = summarise_gap(results, spec, seed)
    doc["wall_s"] = round(time.monotonic() - began, 1)
    write_json(out / "results.json", doc)
    (out / "results.md").write_text("\n".join(markdown(doc)) + "\n")
    return doc


def summarise_gap(
    results: dict[tuple[str, str], BatchResult], spec: StudySpec, seed: int
) -> dict[str, object]:
    """Each plant's study record, and the paired differences between plants."""
    nominal = spec.conditions()[0]
    n = spec.episodes
    strata = np.arange(n) % len(spec.starts_deg)
    boot = stats.resample(
        strata,
        spec.bootstrap,
        np.random.default_rng(seed_sequence(seed, nominal, BOOTSTRAP_STREAM)),
    )
    records, spread, reps = {}, {}, {}
    for plant, result in results.items():
        records[_label(*plant)] = summarise(nominal, result, spec, seed)
        true = {"t2fnn": result.true_deg[0::2], "t1fnn": result.true_deg[1::2]}
        spread[plant] = {net: stats.spread(x, strata) for net, x in true.items()}
        reps[plant] = {net: stats.boot_spread(x, boot) for net, x in true.items()}

    def ratio(plant: tuple[str, str]) -> tuple[float, np.ndarray]:
        est = stats.scalar_ratio(spread[plant]["t2fnn"], spread[plant]["t1fnn"])
        return est, stats.ratio(reps[plant]["t2fnn"], reps[plant]["t1fnn"])

    differences = {}
    for a, b in _compared():
        (ra, rep_a), (rb, rep_b) = ratio(a), ratio(b)
        row: dict[str, object] = {"std_ratio": stats.interval(ra - rb, rep_a - rep_b)}
        for net in ("t2fnn", "t1fnn"):
            row[f"std_{net}_rel"] = stats.interval(
                stats.scalar_ratio(spread[a][net], spread[b][net]) - 1.0,
                stats.ratio(reps[a][net], reps[b][net]) - 1.0,
            )
        row["rms_true_tilt_diff_deg"] = _rms_difference(results[a], results[b])
        differences[f"{_label(*a)} - {_label(*b)}"] = row
    return {"seed": seed, "pairs": n, "plants": records, "differences": differences}


def _compared() -> list[tuple[tuple[str, str], tuple[str, str]]]:
    """Across engines at each sensing, and static against accelerometer on each engine."""
    return [(("mujoco", s), ("native", s)) for s in SENSING] + [
        ((e, "static"), (e, "accelerometer")) for e in ("native", "mujoco")
    ]


def _rms_difference(a: BatchResult, b: BatchResult) -> dict[str, float]:
    """RMS over pairs, samples and axes of the true-tilt difference, per network (deg)."""
    diff = a.true_deg - b.true_deg
    return {
        "t2fnn": float(np.sqrt(np.mean(diff[0::2] ** 2))),
        "t1fnn": float(np.sqrt(np.mean(diff[1::2] ** 2))),
    }


def markdown(doc: dict) -> list[str]:
    """The two tables of results.md."""
    lines = [
        f"Nominal condition, {doc['pairs']} pairs, seed {doc['seed']}; 95 % paired bootstrap "
        "intervals.",
        "",
        "| plant | STD T2FNN (deg) | STD T1FNN (deg) | T2/T1 STD ratio | verdict | "
        "settling T2 - T1 (s) |",
        "|---|---|---|---|---|---|",
    ]
    for label, r in doc["plants"].items():
        std = r["std_deg"]
        lines.append(
            f"| {label} | {fmt_ci(std['t2fnn'], 4)} | {fmt_ci(std['t1fnn'], 4)} | "
            f"{fmt_ci(r['std_ratio'], 3)} | {r['verdict']} | {fmt_ci(r['settle_diff_s'], 3)} |"
        )
    lines += [
        "",
        "| difference | T2/T1 ratio | STD T2FNN (rel.) | STD T1FNN (rel.) | RMS true-tilt "
        "difference T2 / T1 (deg) |",
        "|---|---|---|---|---|",
    ]
    for label, d in doc["differences"].items():
        rms = d["rms_true_tilt_diff_deg"]
        lines.append(
            f"| {label} | {fmt_ci(d['std_ratio'], 3)} | {fmt_ci(d['std_t2fnn_rel'], 3)} | "
            f"{fmt_ci(d['std_t1fnn_rel'], 3)} | {rms['t2fnn']:.4f} / {rms['t1fnn']:.4f} |"
        )
    return lines
