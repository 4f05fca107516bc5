"""leveling-experiment: protocol layout, statistics, closed-loop outcomes, outputs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from leveling_evaluation.experiment import cli, main
from leveling_evaluation.experiment.paper import (
    PAPER_STARTS_DEG,
    across_run_std_deg,
    paper_specs,
    summarise,
)
from leveling_evaluation.experiment.plots import fmt_ci
from leveling_evaluation.experiment.runs import RunResult, RunSpec, run_one
from leveling_evaluation.experiment.study import run_study
from leveling_evaluation.experiment.sweep import MAX_START_DEG, sweep_specs
from tests.leveling_evaluation.test_study import small_spec, stub_simulate

pytestmark = pytest.mark.slow  # experiment protocols of many closed-loop runs


def test_paper_specs_pair_networks_and_separate_runs() -> None:
    specs = paper_specs(seed=3)
    assert len(specs) == 40
    by_seed: dict[int, set[str]] = {}
    for s in specs:
        by_seed.setdefault(s.seed, set()).add(s.controller)
    assert len(by_seed) == 20 and all(v == {"t2fnn", "t1fnn"} for v in by_seed.values())
    assert {s.initial_deg for s in specs} == set(PAPER_STARTS_DEG)
    assert paper_specs(seed=3) == specs and paper_specs(seed=4) != specs


def fake_result(
    controller: str, start: tuple[float, float], theta: np.ndarray, settle: float | None
) -> RunResult:
    t = np.arange(theta.shape[0]) * 0.1
    spec = RunSpec(controller, start, 0)
    return RunResult(spec, settle, settle, (0.0, 0.0), 5.0, t, theta, np.zeros_like(theta))


def test_summary_statistics_match_a_direct_computation() -> None:
    rng = np.random.default_rng(0)
    results = []
    for start in PAPER_STARTS_DEG:
        for net in ("t2fnn", "t1fnn"):
            for r in range(3):
                results.append(fake_result(net, start, rng.normal(size=(50, 2)), 5.0 + r))
    summary = summarise(results)
    expected = np.mean(
        [
            np.stack(
                [
                    r.true_deg
                    for r in results
                    if r.spec.controller == "t2fnn" and r.spec.initial_deg == s
                ]
            )
            .std(axis=0, ddof=1)
            .mean()
            for s in PAPER_STARTS_DEG
        ]
    )
    assert summary["t2fnn"]["mean_std_deg"] == pytest.approx(expected, rel=1e-12)
    assert summary["t2fnn"]["mean_settle_s"] == pytest.approx(6.0)
    assert summary["t2fnn"]["max_settle_s"] == pytest.approx(7.0)
    group = results[:3]
    np.testing.assert_allclose(
        across_run_std_deg(group), np.stack([r.true_deg for r in group]).std(axis=0, ddof=1)
    )


def test_a_never_levelled_run_has_no_max() -> None:
    theta = np.zeros((10, 2))
    results = [fake_result("t2fnn", PAPER_STARTS_DEG[0], theta, s) for s in (5.0, None)]
    results += [fake_result("t1fnn", PAPER_STARTS_DEG[0], theta, 5.0)] * 2
    summary = summarise(results)
    assert (
        summary["t2fnn"]["levelled_within_20_s"] == 1 and summary["t2fnn"]["max_settle_s"] is None
    )


@pytest.mark.parametrize("controller", ["t2fnn", "t1fnn", "pi"])
def test_every_controller_levels_the_papers_first_start(controller: str) -> None:
    result = run_one(RunSpec(controller, (5.8, 2.7), seed=11, duration_s=25.0))
    assert result.settle_s is not None and result.settle_s <= 20.0
    assert max(abs(v) for v in result.final_true_deg) < 0.2
    assert result.settle_s >= 0.9 * result.travel_floor_s  # nothing beats the units' speed


def test_sweep_specs_cover_the_ranges_and_share_payloads() -> None:
    specs = sweep_specs(40, seed=5)
    assert len(specs) == 120
    assert sweep_specs(40, seed=5) == specs
    for s in specs:
        assert 20 <= s.payload_mass_kg <= 80 and 0.1 <= s.cog_depth_m <= 0.5
        assert 0 <= s.noise_std_deg <= 0.05 and max(map(abs, s.initial_deg)) <= MAX_START_DEG
    for i in range(40):
        same = [s for s in specs if s.tags["payload"] == i]
        assert {s.controller for s in same} == {"t2fnn", "t1fnn", "pi"}
        assert len({(s.initial_deg, s.payload_mass_kg, s.seed) for s in same}) == 1


def test_a_sweep_without_runs_tabulates_no_rate(tmp_path: Path) -> None:
    doc = cli.run_sweep(tmp_path, 0, seed=1, jobs=1, model_path="")
    table = (tmp_path / "results.md").read_text().splitlines()
    assert all(s["runs"] == 0 and s["success_rate"] is None for s in doc["summary"].values())
    assert [row.split(" | ")[2] for row in table[2:]] == ["n/a"] * len(doc["summary"])


def test_cli_paper_sweep_and_report(tmp_path: Path) -> None:
    paper_dir, sweep_dir = tmp_path / "paper", tmp_path / "sweep"
    assert main(["paper", "--out", str(paper_dir), "--runs", "2", "--jobs", "2"]) == 0
    doc = json.loads((paper_dir / "results.json").read_text())
    assert len(doc["runs"]) == 16
    run = doc["runs"][0]
    assert {"network", "initial_deg", "seed", "settle_s", "final_true_deg"} <= run.keys()
    for net in ("t2fnn", "t1fnn"):
        assert {"mean_settle_s", "max_settle_s", "mean_std_deg"} <= doc["summary"][net].keys()
        assert doc["summary"][net]["levelled_within_20_s"] == 8
    assert (paper_dir / "fig7_start0.png").stat().st_size > 10_000
    assert (paper_dir / "fig8_start3.png").exists() and (paper_dir / "results.md").exists()
    assert main(["sweep", "--out", str(sweep_dir), "--payloads", "3", "--jobs", "1"]) == 0
    sweep = json.loads((sweep_dir / "results.json").read_text())
    assert set(sweep["summary"]) == {"t2fnn", "t1fnn", "pi"}
    comp = doc["comparison"]
    assert comp["n_pairs"] == 8 and comp["std_ratio"]["ci95"][0] <= comp["std_ratio"]["estimate"]
    study_dir = tmp_path / "study"
    run_study(study_dir, small_spec(episodes=40), seed=1, jobs=1, simulate=stub_simulate)
    report = tmp_path / "docs" / "results.md"
    args = ["report", "--paper", str(paper_dir), "--sweep", str(sweep_dir), "--out", str(report)]
    assert main([*args, "--study", str(study_dir)]) == 0
    text = report.read_text()
    mean = doc["summary"]["t2fnn"]["mean_settle_s"]
    assert f"{mean:.2f}" in text and (tmp_path / "docs" / "figures" / "fig7_start0.png").exists()
    assert fmt_ci(comp["std_ratio"]) in text  # the protocol's ratio with its interval
    assert "| payload mass | 20-80 | 40 | 0.500 [0.500, 0.500] | T2FNN more consistent |" in text
    assert "How much a 5-run protocol can vary" in text and "backlash" in text
    assert (tmp_path / "docs" / "figures" / "study_std_ratio.png").exists()


def test_the_protocols_on_mujoco_and_the_report_of_both_engines(tmp_path: Path) -> None:
    dirs = {}
    for engine in ("native", "mujoco"):
        out = dirs[engine] = tmp_path / engine
        flags = ["--engine", engine, "--jobs", "2"]
        assert main(["paper", "--out", str(out / "paper"), "--runs", "2", *flags]) == 0
        assert main(["sweep", "--out", str(out / "sweep"), "--payloads", "2", *flags]) == 0
        spec = small_spec(episodes=40, engine=engine)
        run_study(out / "study", spec, seed=1, jobs=1, simulate=stub_simulate)
    mj = json.loads((dirs["mujoco"] / "paper" / "results.json").read_text())
    assert mj["engine"] == "mujoco" and len(mj["runs"]) == 16
    # The protocol levels on the second plant too, every run within the paper's 20 s.
    assert all(s["levelled_within_20_s"] == 8 for s in mj["summary"].values())
    native = json.loads((dirs["native"] / "paper" / "results.json").read_text())
    settle = {d["engine"]: [r["settle_s"] for r in d["runs"]] for d in (native, mj)}
    assert settle["native"] != settle["mujoco"]  # two plants, not one run twice
    assert max(abs(a - b) for a, b in zip(*settle.values(), strict=True)) < 0.5
    report = tmp_path / "results.md"
    n = dirs["native"]
    args = ["report", "--paper", str(n / "paper"), "--sweep", str(n / "sweep")]
    assert (
        main(
            [
                *args,
                "--study",
                str(n / "study"),
                "--mujoco",
                str(dirs["mujoco"]),
                "--out",
                str(report),
            ]
        )
        == 0
    )
    text = report.read_text()
    assert "## The same on the second plant (MuJoCo)" in text
    mean = mj["summary"]["t2fnn"]["mean_settle_s"]
    assert f"| MuJoCo | T2FNN | 8 of 8 [68, 100 %] | {mean:.2f} |" in text
    assert f"| {fmt_ci(mj['comparison']['std_ratio'])} | {mj['comparison']['verdict']} |" in text
    # The stub gives both studies the same numbers: every verdict agrees, intervals overlap.
    assert "| payload mass | 20-80 | MuJoCo | 40 | 0.500 [0.500, 0.500] |" in text
    assert "The verdicts agree between the engines in 4 of 4 conditions; in 0 the two" in text
    assert "the verdicts do not depend on the plant model" in text
    assert "| MuJoCo | PI baseline |" in text


def test_cli_errors_are_one_line(tmp_path: Path, capsys) -> None:
    assert (
        main(
            ["paper", "--out", str(tmp_path), "--model", str(tmp_path / "none.json"), "--runs", "2"]
        )
        == 1
    )
    err = capsys.readouterr().err.strip()
    assert (
        err.startswith("leveling-experiment:") and "no such model file" in err and "\n" not in err
    )
