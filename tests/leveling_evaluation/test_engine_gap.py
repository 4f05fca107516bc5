"""`leveling-experiment engine-gap`: static sensing reads the true tilt exactly, the
differences between plants against known answers, and the accelerometer plant is the
study's own closed loop."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from angle_sensor_sim.model import InclinometerBatch
from cable_rig_sim.params import RigParams
from leveling_evaluation.episodes import BatchResult
from leveling_evaluation.experiment import engine_gap, main, study
from leveling_evaluation.experiment.report import _engine_gap_section
from leveling_evaluation.experiment.study_spec import load_spec, pair_specs

from .test_study import small_spec


@pytest.mark.parametrize("engine", ["native", "mujoco"])
def test_static_sensing_reads_the_true_tilt_mid_motion(engine: str) -> None:
    """Fed g up(theta), the inclinometer's raw angles are the true tilt while the table
    rocks, and the force is g long; a narrow table (diagonals far from orthogonal) too."""
    spec = load_spec(episodes=8)
    nominal = spec.conditions()[0]
    episodes = [e for i in range(2) for e in pair_specs(spec, nominal, 1, i)]
    configs = [dataclasses.replace(e, engine=engine).episode_config() for e in episodes]
    rigs = [c.rig for c in configs[:3]] + [dataclasses.replace(configs[3].rig, half_width_m=0.2)]
    sensors = [c.sensor for c in configs[:3]]
    sensors.append(dataclasses.replace(configs[3].sensor, half_width_m=0.2))
    seeds = [c.seed for c in configs]
    batch = engine_gap._static_batch(engine, rigs, seeds)
    sensor = InclinometerBatch(sensors, seeds, [c.sensor_errors for c in configs])
    batch.command(np.tile([0.02, -0.03], (batch.n, 1)))
    for _ in range(60):
        batch.step(0.01)
    force, true_deg = batch.specific_force_m_s2, np.degrees(batch.true_tilt_rad)
    felt = sensor.raw_angles_deg(batch.plant.specific_force_m_s2)
    assert np.abs(felt - true_deg).max() > 0.01  # deg: the accelerometer feels the rocking
    np.testing.assert_allclose(sensor.raw_angles_deg(force), true_deg, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(force, axis=1), RigParams().gravity_m_s2)
    assert np.all(force[:, 2] > 0.0)
    with pytest.raises(ValueError, match="sensing must be one of"):
        engine_gap.simulate(episodes, "ideal")


def _result(true_deg: np.ndarray) -> BatchResult:
    settle = np.full(true_deg.shape[0], 3.0)
    return BatchResult(
        t_s=np.arange(true_deg.shape[1]) * 0.1,
        true_deg=true_deg,
        unit_pos_m=np.zeros_like(true_deg),
        settle_s=settle,
        settle_measured_s=settle,
        final_true_deg=true_deg[:, -1],
        travel_m=np.zeros(true_deg.shape[0]),
    )


def test_differences_between_plants_against_known_answers() -> None:
    """A plant whose every tilt is 1.1 times another's: both networks' STDs 10 % larger in
    every replicate, the same ratio, RMS difference 0.1 of the tilts'; each plant's record
    is the study's summary of its episodes."""
    spec = small_spec(episodes=24, bootstrap=200)
    rng = np.random.default_rng(4)
    base = rng.normal(size=(48, 30, 2))
    results = {
        ("native", "accelerometer"): _result(base),
        ("native", "static"): _result(base[::-1].copy()),
        ("mujoco", "accelerometer"): _result(1.1 * base),
        ("mujoco", "static"): _result(base[::-1] + 0.5),
    }
    doc = engine_gap.summarise_gap(results, spec, seed=3)
    gap = doc["differences"]["mujoco, accelerometer - native, accelerometer"]
    for net, first in (("t2fnn", 0), ("t1fnn", 1)):
        rel = gap[f"std_{net}_rel"]
        assert rel["estimate"] == pytest.approx(0.1)
        assert rel["ci95"] == pytest.approx([0.1, 0.1])
        rms = np.sqrt(np.mean((0.1 * base[first::2]) ** 2))
        assert gap["rms_true_tilt_diff_deg"][net] == pytest.approx(rms)
    assert gap["std_ratio"]["estimate"] == pytest.approx(0.0, abs=1e-12)
    assert gap["std_ratio"]["ci95"] == pytest.approx([0.0, 0.0], abs=1e-12)
    shifted = doc["differences"]["mujoco, static - native, static"]  # a constant shift
    assert shifted["std_ratio"]["ci95"] == pytest.approx([0.0, 0.0], abs=1e-12)
    assert shifted["rms_true_tilt_diff_deg"]["t2fnn"] == pytest.approx(0.5)
    nominal = spec.conditions()[0]
    for (engine, sensing), result in results.items():
        record = doc["plants"][f"{engine}, {sensing}"]
        assert record == study.summarise(nominal, result, spec, 3)
    assert len(doc["differences"]) == 4
    section = "\n".join(_engine_gap_section(doc))  # docs/results.md's paragraph
    assert "0.000] with the accelerometer (within noise)" in section
    assert "| native, static - native, accelerometer |" in section


def test_the_accelerometer_plant_is_the_studys_closed_loop(tmp_path: Path) -> None:
    """The CLI runs the four plants; native with its accelerometer gives the study's own
    nominal record for the same spec and seed, and the tables show every plant."""
    overrides = {"episodes": 4, "duration_s": 5.0, "bootstrap": 100, "factors": []}
    spec = small_spec(**overrides)
    spec_file = tmp_path / "spec.json"
    spec_file.write_text(json.dumps({**spec.to_json(), **overrides}))
    out = tmp_path / "gap"
    assert main(["engine-gap", "--out", str(out), "--spec", str(spec_file), "--jobs", "1"]) == 0
    doc = json.loads((out / "results.json").read_text())
    studied = study.run_study(tmp_path / "study", spec, seed=1, jobs=1)
    (record,) = studied["conditions"]
    assert doc["plants"]["native, accelerometer"]["std_ratio"] == record["std_ratio"]
    static = doc["plants"]["native, static"]["std_ratio"]
    assert static != record["std_ratio"]  # the sensor felt something else
    table = (out / "results.md").read_text()
    for engine, sensing in engine_gap.PLANTS:
        assert f"| {engine}, {sensing} |" in table
    assert "| mujoco, static - native, static |" in table


def _condition(ratio: float, lo: float, hi: float, verdict: str) -> dict:
    return {
        "factor": "nominal",
        "field": "",
        "level": "nominal",
        "n_pairs": 1000,
        "std_ratio": {"estimate": ratio, "ci95": [lo, hi]},
        "verdict": verdict,
        "settle_diff_s": {"estimate": 0.0, "ci95": [0.0, 0.0]},
        "success": {"t2fnn": 1.0, "t1fnn": 1.0},
    }


@pytest.mark.parametrize(
    ("mujoco", "says"),
    [
        ((1.014, 1.002, 1.025, "T2FNN less consistent"), "a weak one"),
        ((0.968, 0.954, 0.981, "T2FNN more consistent"), "depend on the plant model"),
        ((1.004, 0.994, 1.015, "indistinguishable"), "do not depend on the plant model"),
    ],
)
def test_the_report_reads_the_engines_verdicts_by_their_intervals(
    mujoco: tuple[float, float, float, str], says: str
) -> None:
    """Intervals that overlap with verdicts that differ: weak; apart: the plant matters."""
    from leveling_evaluation.experiment.report import _engines_study

    native = {"conditions": [_condition(1.005, 0.993, 1.016, "indistinguishable")]}
    mj = {"episodes": 1000, "seed": 1, "conditions": [_condition(*mujoco)]}
    text = "\n".join(_engines_study(native, mj))
    assert says in text
    overlap = "no" if says == "depend on the plant model" else "yes"
    assert f"| 100.0 % / 100.0 % | {overlap} |" in text
