"""The study runner: statistics against brute force and known values, pairing, seeds that do
not depend on the split, resume, the results.json shape, spec errors.

A stub simulator stands in for the closed loop (fast, and its answer is known: a T2FNN
episode deviates from the common trajectory by exactly half its T1FNN partner's noise).
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from leveling_evaluation.episodes import BatchResult, EpisodeSpec
from leveling_evaluation.experiment import main, stats, study, study_spec
from leveling_evaluation.experiment.study_spec import (
    Condition,
    StudySpecError,
    load_spec,
    pair_specs,
    parse_spec,
)

T2_NOISE_SHARE = 0.5


def stub_simulate(specs, sample_period_s: float = 0.1) -> BatchResult:
    """Decay from the start plus seeded noise scaled by the spec; T2FNN gets half."""
    k = round(specs[0].duration_s / sample_period_s)
    t = (np.arange(k) + 1) * sample_period_s
    rows = []
    for s in specs:
        rng = np.random.default_rng(s.seed)
        share = T2_NOISE_SHARE if s.controller == "t2fnn" else 1.0
        scale = share * (s.noise_std_deg + 0.01 * s.wind_force_std_n) * s.payload_mass_kg / 50.0
        theta = np.outer(np.exp(-t / 1.5), s.initial_deg) + scale * rng.normal(size=(k, 2))
        theta += np.array(s.bias_deg)
        outside = np.flatnonzero(np.any(np.abs(theta) >= 0.2, axis=1))
        settle = (
            0.0 if outside.size == 0 else (math.inf if outside[-1] == k - 1 else t[outside[-1] + 1])
        )
        rows.append((theta, settle))
    true = np.stack([r[0] for r in rows])
    settle = np.array([r[1] for r in rows])
    return BatchResult(
        t_s=t,
        true_deg=true,
        unit_pos_m=np.zeros_like(true),
        settle_s=settle,
        settle_measured_s=settle,
        final_true_deg=true[:, -1],
        travel_m=np.zeros(len(rows)),
    )


def small_spec(**overrides):
    doc = {
        "episodes": 24,
        "duration_s": 5.0,
        "bootstrap": 300,
        "batch_pairs": 5,
        "protocol_repeats": 40,
        "starts_deg": [[5.8, 2.7], [-5.0, -5.0]],
        "defaults": {},
        "training_adjustments": 6,
        "factors": [
            {"name": "sensor noise", "field": "noise_std_deg", "unit": "deg", "levels": [0.1, 0.3]},
            {
                "name": "payload mass",
                "field": "payload_mass_kg",
                "unit": "kg",
                "levels": [[20, 80]],
            },
            {"name": "backlash", "field": "rig:backlash_m", "unit": "m", "levels": []},
        ],
    }
    doc.update(overrides)
    return parse_spec(doc)


# --- statistics --------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("k", "n", "lo", "hi"),
    [(5, 10, 0.2366, 0.7634), (0, 10, 0.0, 0.2775), (10, 10, 0.7225, 1.0), (1, 20, 0.0089, 0.2361)],
)
def test_wilson_matches_known_values(k: int, n: int, lo: float, hi: float) -> None:
    got = stats.wilson_interval(k, n)
    assert got == pytest.approx((lo, hi), abs=5e-5)


def test_wilson_bounds_solve_the_score_equation() -> None:
    z = stats.Z95
    for k, n in [(3, 17), (81, 263), (999, 1000)]:
        p_hat = k / n
        for p in stats.wilson_interval(k, n):
            assert (p_hat - p) ** 2 == pytest.approx(z * z * p * (1 - p) / n, rel=1e-9)
    with pytest.raises(ValueError):
        stats.wilson_interval(3, 2)


def test_bootstrap_equals_brute_force_resampling() -> None:
    rng = np.random.default_rng(4)
    strata = np.array([0] * 7 + [1] * 11 + [2] * 6)
    rng.shuffle(strata)
    x = rng.normal(size=(strata.size, 9, 2)) + 5.0  # offset: the sums are centred inside
    y = rng.normal(size=strata.size)
    res = stats.resample(strata, 60, np.random.default_rng(9))
    fast_spread, fast_mean = stats.boot_spread(x, res), stats.boot_mean(y, res)
    for b in range(res.n_boot):
        idx = np.concatenate(
            [rows[draw[b]] for rows, draw in zip(res.rows, res.draws, strict=True)]
        )
        assert fast_spread[b] == pytest.approx(stats.spread(x[idx], strata[idx]), rel=1e-11)
        assert fast_mean[b] == pytest.approx(y[idx].mean(), rel=1e-12)


def test_bootstrap_sd_of_a_mean_is_the_plug_in_standard_error() -> None:
    y = np.random.default_rng(1).normal(size=40)
    res = stats.resample(np.zeros(40, dtype=int), 20_000, np.random.default_rng(2))
    expected = y.std(ddof=0) / math.sqrt(y.size)  # the ideal bootstrap's exact value
    assert stats.boot_mean(y, res).std() == pytest.approx(expected, rel=0.03)


def test_the_ratio_interval_covers_the_true_ratio_95_percent_of_the_time() -> None:
    """Correlated pairs (r = 0.8) whose T2FNN deviations have 0.9 times the T1FNN's SD:
    the expected across-run STDs are in ratio 0.9 exactly. 500 data sets of 400 pairs over
    4 starts (at 200 pairs the percentile interval covers about 92 %, at 400-1000 95 %)."""
    rng = np.random.default_rng(11)
    strata = np.arange(400) % 4
    covered = 0
    for _ in range(500):
        z, e = rng.normal(size=(2, 400, 5, 2))
        t1, t2 = z, 0.9 * (0.8 * z + 0.6 * e)
        res = stats.resample(strata, 400, rng)
        ratio = stats.ratio(stats.boot_spread(t2, res), stats.boot_spread(t1, res))
        ci = stats.interval(stats.spread(t2, strata) / stats.spread(t1, strata), ratio)["ci95"]
        covered += ci[0] <= 0.9 <= ci[1]
    assert 0.92 <= covered / 500 <= 0.98  # binomial SD of the coverage: 1 %


def test_verdict_is_decided_by_the_interval() -> None:
    assert stats.verdict([0.80, 0.97]) == "T2FNN more consistent"
    assert stats.verdict([1.01, 1.30]) == "T2FNN less consistent"
    assert stats.verdict([0.90, 1.05]) == "indistinguishable"


def test_summary_of_exactly_scaled_pairs() -> None:
    """T2FNN deviations exactly half of T1FNN's: ratio 0.5 with a zero-width interval,
    every 5-run protocol 0.5 too; identical networks give exactly 1."""
    spec = small_spec(episodes=40, bootstrap=200)
    rng = np.random.default_rng(3)
    common = rng.normal(size=(1, 30, 2))  # the trajectory every run shares
    noise = rng.normal(size=(40, 30, 2))
    for share, verdict in ((0.5, "T2FNN more consistent"), (1.0, "indistinguishable")):
        true = np.empty((80, 30, 2))
        true[0::2], true[1::2] = common + share * noise, common + noise
        settle = np.tile([3.0, 4.0], 40)
        zero = np.zeros(80)
        result = BatchResult(np.arange(30) * 0.1, true, 0 * true, settle, settle, true[:, -1], zero)
        rec = study.summarise(Condition("nominal", "", None), result, spec, seed=1)
        assert rec["std_ratio"]["estimate"] == pytest.approx(share, rel=1e-12)
        assert rec["std_ratio"]["ci95"] == pytest.approx([share, share], rel=1e-9)
        assert rec["verdict"] == verdict
        assert rec["protocol_5run"]["ratio_range95"] == pytest.approx([share, share], rel=1e-9)
        assert rec["settle_diff_s"]["estimate"] == pytest.approx(-1.0)
        assert rec["successes"] == {"t2fnn": 40, "t1fnn": 40}
    four_starts = small_spec(episodes=40, starts_deg=[[5.8, 2.7], [1, 1], [2, 2], [3, 3]])
    few = study.summarise(Condition("nominal", "", None), result, four_starts, 1)
    assert few["protocol_5run"] is None  # 10 pairs per start: too few to draw 5-run protocols


# --- pairing and seeds -------------------------------------------------------------------


def test_pairs_differ_only_by_network_and_draw_within_the_level() -> None:
    spec = small_spec()
    cond = Condition("payload mass", "payload_mass_kg", (20.0, 80.0))
    pairs = [pair_specs(spec, cond, seed=7, index=i) for i in range(spec.episodes)]
    for i, (t2, t1) in enumerate(pairs):
        assert (t2.controller, t1.controller) == ("t2fnn", "t1fnn")
        assert dataclasses.replace(t1, controller="t2fnn") == t2
        assert 20.0 <= t2.payload_mass_kg <= 80.0 and t2.noise_std_deg == 0.03
        assert t2.initial_deg == spec.starts_deg[i % 2]
    assert len({p[0].seed for p in pairs}) == spec.episodes
    assert len({p[0].payload_mass_kg for p in pairs}) == spec.episodes
    bias = pair_specs(small_spec(), Condition("bias", "bias_deg", 0.2), 7, 0)[0]
    assert bias.bias_deg == (0.2, 0.2)


def test_a_pair_depends_on_seed_field_level_and_index_only() -> None:
    cond = Condition("sensor noise", "noise_std_deg", 0.1)
    a = pair_specs(small_spec(), cond, 7, 3)
    b = pair_specs(small_spec(episodes=50, batch_pairs=2, factors=[]), cond, 7, 3)
    assert a == b
    assert pair_specs(small_spec(), cond, 8, 3) != a
    assert pair_specs(small_spec(), Condition("x", "noise_std_deg", 0.2), 7, 3)[0].seed != a[0].seed


def test_rig_and_sensor_fields_go_through_the_spec() -> None:
    spec = small_spec(
        factors=[{"name": "dropouts", "field": "sensor:dropout_probability", "levels": [0.1]}]
    )
    cond = spec.conditions()[1]
    t2, _ = pair_specs(spec, cond, 1, 0)
    assert t2.sensor == (("dropout_probability", 0.1),)
    assert t2.episode_config().sensor.dropout_probability == 0.1


# --- the runner --------------------------------------------------------------------------


def _conditions(out: Path) -> list[dict]:
    return json.loads((out / "results.json").read_text())["conditions"]


def test_same_numbers_however_the_work_is_split(tmp_path: Path) -> None:
    one = study.run_study(tmp_path / "a", small_spec(), seed=5, jobs=1, simulate=stub_simulate)
    two = study.run_study(
        tmp_path / "b", small_spec(batch_pairs=7), seed=5, jobs=2, simulate=stub_simulate
    )
    assert one["conditions"] == two["conditions"] and len(one["conditions"]) == 4
    other = study.run_study(tmp_path / "c", small_spec(), seed=6, jobs=1, simulate=stub_simulate)
    assert other["conditions"] != one["conditions"]


def test_results_json_shape_and_stub_numbers(tmp_path: Path) -> None:
    doc = study.run_study(tmp_path, small_spec(), seed=2, jobs=1, simulate=stub_simulate)
    assert doc["seed"] == 2 and doc["episodes"] == 24 and doc["complete"]
    assert doc["pending_factors"] == [{"name": "backlash", "field": "rig:backlash_m"}]
    assert [c["factor"] for c in doc["conditions"]] == [
        "nominal",
        "sensor noise",
        "sensor noise",
        "payload mass",
    ]
    for c in doc["conditions"]:
        assert isinstance(c["factor"], str) and isinstance(c["level"], float | int | str)
        assert c["n_pairs"] == 24
        for key in ("std_ratio", "settle_diff_s"):
            lo, hi = c[key]["ci95"]
            assert lo <= c[key]["estimate"] <= hi
        assert set(c["success"]) == {"t2fnn", "t1fnn"}
        assert all(0.0 <= p <= 1.0 for p in c["success"].values())
        assert c["std_ratio"]["estimate"] == pytest.approx(T2_NOISE_SHARE, rel=1e-9)
        assert c["verdict"] == "T2FNN more consistent"
    assert doc["conditions"][3]["level"] == "20-80"
    assert (tmp_path / "std_ratio.png").stat().st_size > 10_000
    table = (tmp_path / "results.md").read_text()
    assert "0.500 [0.500, 0.500]" in table and "payload mass | 20-80 | 24" in table


class Interrupt:
    """A simulator that is stopped (Ctrl-C) at its n-th call, and counts episodes."""

    def __init__(self, stop_at: int | None) -> None:
        self.calls, self.episodes, self.stop_at = 0, 0, stop_at

    def __call__(self, specs):
        self.calls += 1
        if self.calls == self.stop_at:
            raise KeyboardInterrupt
        self.episodes += len(specs)
        return stub_simulate(specs)


def test_an_interrupted_study_resumes_without_redoing_conditions(tmp_path: Path) -> None:
    spec = small_spec()  # 24 pairs in batches of 5: 5 calls per condition
    first = Interrupt(stop_at=8)
    with pytest.raises(KeyboardInterrupt):
        study.run_study(tmp_path, spec, seed=3, jobs=1, simulate=first)
    partial = json.loads((tmp_path / "results.json").read_text())
    assert not partial["complete"] and len(partial["conditions"]) == 1
    second = Interrupt(stop_at=None)
    resumed = study.run_study(tmp_path, spec, seed=3, jobs=1, simulate=second)
    assert second.episodes == 3 * 2 * 24  # the three conditions not finished before
    fresh = study.run_study(tmp_path / "fresh", spec, seed=3, jobs=1, simulate=stub_simulate)
    assert resumed["conditions"] == fresh["conditions"]
    third = Interrupt(stop_at=None)
    more = small_spec(
        factors=[
            *spec.to_json()["factors"][:1],
            {"name": "gusts", "field": "wind_force_std_n", "levels": [1.0]},
        ]
    )
    study.run_study(tmp_path, more, seed=3, jobs=1, simulate=third)
    assert third.episodes == 2 * 24  # only the new level runs


def test_training_levels_train_once_and_are_cached(tmp_path: Path, monkeypatch) -> None:
    trained = []

    def fake_train(tolerance, seed, path, adjustments, stretch_adjustments):
        trained.append((tolerance, seed))
        Path(path).write_text("{}")
        return {"tolerance_deg": list(tolerance), "pairs": adjustments, "model_path": path}

    monkeypatch.setattr(study, "train_operator_model", fake_train)
    seen = []

    def recording(specs):
        seen.extend({s.model_path for s in specs})
        return stub_simulate(specs)

    factor = {
        "name": "training",
        "field": "operator_tolerance_deg",
        "levels": [[0.1, 0.3], [0.6, 1.5]],
    }
    spec = small_spec(factors=[factor])
    doc = study.run_study(tmp_path, spec, seed=1, jobs=1, simulate=recording)
    assert len(trained) == 2 and len(doc["models"]) == 2
    paths = {m["model_path"] for m in doc["models"]}
    assert set(seen) == paths | {""}  # the nominal condition runs the shipped model
    for file in (tmp_path / "conditions").iterdir():
        file.unlink()
    study.run_study(tmp_path, spec, seed=1, jobs=1, simulate=recording)
    assert len(trained) == 2  # models come from DIR/models the second time


# --- specs and the command line ----------------------------------------------------------


def test_the_default_spec_sweeps_every_factor() -> None:
    spec = load_spec()
    assert spec.episodes == 1000 and spec.duration_s == 20.0 and not spec.pending
    fields = {f.field for f in spec.factors}
    assert fields == {
        "noise_std_deg",
        "bias_deg",
        "wind_force_std_n",
        "payload_mass_kg",
        "cog_depth_m",
        "operator_tolerance_deg",
        "unit_backlash_mm",
        "drift_deg_per_sqrt_s",
        "misalignment_deg",
    }
    # The nominal condition and one per level: 37 conditions, 74 000 episodes.
    assert len(spec.conditions()) == 1 + sum(len(f.levels) for f in spec.factors) == 37


def test_a_change_of_the_simulating_code_reruns_every_condition(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    spec = small_spec()
    study.run_study(tmp_path, spec, seed=3, jobs=1, simulate=stub_simulate)
    again = Interrupt(stop_at=None)
    study.run_study(tmp_path, spec, seed=3, jobs=1, simulate=again)
    assert again.episodes == 0  # the same code: every record is reused
    monkeypatch.setattr(study_spec, "code_fingerprint", lambda: "another simulator")
    changed = Interrupt(stop_at=None)
    study.run_study(tmp_path, spec, seed=3, jobs=1, simulate=changed)
    assert changed.episodes == len(spec.conditions()) * 2 * spec.episodes


@pytest.mark.parametrize(
    ("factor", "message"),
    [
        (
            {"name": "b", "field": "rig:backlash_mm", "levels": [0.1]},
            "RigParams has no field 'backlash_mm'",
        ),
        ({"name": "b", "field": "sensor:nope", "levels": [0.1]}, "InclinometerParams has no field"),
        ({"name": "b", "field": "mass", "levels": [1.0]}, "is not one of"),
        ({"name": "b", "field": "noise_std_deg", "levels": [[0.3, 0.1]]}, "lo <= hi"),
        ({"name": "b", "field": "noise_std_deg", "levels": ["x"]}, "finite number"),
        ({"name": "b", "field": "operator_tolerance_deg", "levels": [0.3]}, "tolerance range"),
    ],
)
def test_bad_factors_are_refused(factor: dict, message: str) -> None:
    with pytest.raises(StudySpecError, match=message):
        small_spec(factors=[factor])


def test_a_field_without_a_default_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    @dataclasses.dataclass(frozen=True)
    class Required:
        stiffness_n_per_m: float

    monkeypatch.setattr(study_spec, "RigParams", Required)
    with pytest.raises(StudySpecError, match=r"Required\.stiffness_n_per_m has no default"):
        small_spec(factors=[{"name": "k", "field": "rig:stiffness_n_per_m", "levels": [1.0]}])


def test_cli_errors_are_one_line(tmp_path: Path, capsys) -> None:
    spec = tmp_path / "spec.yaml"
    spec.write_text("factors:\n  - {name: b, field: 'rig:no_such_field_m', levels: [0.001]}\n")
    assert main(["study", "--out", str(tmp_path / "o"), "--spec", str(spec)]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("leveling-experiment:") and "no_such_field_m" in err and "\n" not in err
    spec.write_text("episode: 10\n")
    assert main(["study", "--out", str(tmp_path / "o"), "--spec", str(spec)]) == 1
    assert "unknown key(s) episode" in capsys.readouterr().err
    assert main(["study", "--out", str(tmp_path / "o"), "--seed", "-1"]) == 1
    assert "--seed must be >= 0" in capsys.readouterr().err


def test_the_training_stretches_are_part_of_the_key_and_checked() -> None:
    default, one = small_spec(), small_spec(training_stretch_adjustments=0)
    assert default.training_stretch_adjustments == 10 and one.training_stretch_adjustments == 0
    cond = default.conditions()[0]
    assert default.condition_key(cond, 1) != one.condition_key(cond, 1)
    for bad in (-1, 2.5, True, "10"):
        with pytest.raises(StudySpecError, match="training_stretch_adjustments must be"):
            small_spec(training_stretch_adjustments=bad)


def test_the_engine_goes_to_every_episode_and_into_the_condition_key() -> None:
    native, mujoco = small_spec(), small_spec(engine="mujoco")
    for spec, engine in ((native, "native"), (mujoco, "mujoco")):
        for cond in spec.conditions():
            assert {e.engine for e in pair_specs(spec, cond, 1, 0)} == {engine}
    cond = native.conditions()[0]
    assert native.condition_key(cond, 1) != mujoco.condition_key(cond, 1)
    with pytest.raises(StudySpecError, match="engine must be one of native, mujoco"):
        small_spec(engine="ode")
    shipped = load_spec(study_spec.DEFAULT_SPEC_PATH.with_name("study_mujoco.yaml"))
    assert shipped.engine == "mujoco" and shipped.episodes == 1000
    assert [f.field for f in shipped.factors] == [
        "noise_std_deg",
        "wind_force_std_n",
        "unit_backlash_mm",
    ]
    assert load_spec(engine="mujoco").engine == "mujoco" and load_spec().engine == "native"


@pytest.mark.slow
def test_a_mujoco_study_gives_the_same_numbers_however_the_work_is_split(tmp_path: Path) -> None:
    spec = small_spec(
        engine="mujoco",
        episodes=4,
        duration_s=2.0,
        batch_pairs=4,
        factors=[{"name": "payload swing", "field": "wind_force_std_n", "levels": [2.0]}],
    )
    one = study.run_study(tmp_path / "a", spec, seed=2, jobs=1)
    split = dataclasses.replace(spec, batch_pairs=1)
    two = study.run_study(tmp_path / "b", split, seed=2, jobs=2)
    assert one["conditions"] == two["conditions"] and len(one["conditions"]) == 2
    assert one["engine"] == "mujoco"


def test_episode_specs_built_by_the_study_are_valid() -> None:
    spec = load_spec()
    for cond in spec.conditions():
        if cond.field != "operator_tolerance_deg":
            t2, _ = pair_specs(spec, cond, 1, 0)
            assert isinstance(t2, EpisodeSpec) and t2.episode_config().duration_s == 20.0


@pytest.mark.slow
def test_a_small_real_study_from_the_command_line(tmp_path: Path) -> None:
    spec = tmp_path / "spec.json"
    spec.write_text(
        json.dumps(
            {
                "duration_s": 9.0,
                "bootstrap": 200,
                "batch_pairs": 3,
                "protocol_repeats": 50,
                "factors": [{"name": "sensor noise", "field": "noise_std_deg", "levels": [0.1]}],
            }
        )
    )
    out = tmp_path / "study"
    assert (
        main(["study", "--out", str(out), "--episodes", "8", "--jobs", "2", "--spec", str(spec)])
        == 0
    )
    doc = json.loads((out / "results.json").read_text())
    assert doc["complete"] and doc["last_run"]["episodes"] == 32
    for c in doc["conditions"]:
        assert c["n_pairs"] == 8 and c["verdict"] in stats.VERDICTS
        assert c["successes"] == {"t2fnn": 8, "t1fnn": 8}  # every start levels within 9 s
        lo, hi = c["std_ratio"]["ci95"]
        assert 0.0 < lo <= c["std_ratio"]["estimate"] <= hi
        assert abs(c["settle_diff_s"]["estimate"]) < 1.0
    noisy, nominal = doc["conditions"][1], doc["conditions"][0]
    assert noisy["std_deg"]["t1fnn"]["estimate"] > nominal["std_deg"]["t1fnn"]["estimate"]
    assert (out / "std_ratio.png").exists() and "sensor noise | 0.1 | 8 |" in (
        out / "results.md"
    ).read_text()


def test_the_t_interval_over_a_few_estimates() -> None:
    # Three values: mean 2, SD 1, half-width t(0.975, 2) / sqrt(3) = 4.303 / 1.732.
    got = stats.t_interval(np.array([1.0, 2.0, 3.0]))
    assert got["estimate"] == 2.0
    assert got["ci95"] == pytest.approx([2.0 - 4.303 / math.sqrt(3), 2.0 + 4.303 / math.sqrt(3)])
    with pytest.raises(ValueError, match="2 to 11"):
        stats.t_interval(np.array([1.0]))


def test_sessions_run_the_studys_model_first_then_models_of_their_own(tmp_path: Path) -> None:
    """`leveling-experiment sessions`: session 0 is the study's own model and record; the
    others come from sessions of their own, on the same pairs; the report shows them."""
    from leveling_evaluation.experiment.cli import main
    from leveling_evaluation.experiment.report import _sessions_section
    from leveling_evaluation.experiment.sessions import run_sessions

    factor = {"name": "training", "field": "operator_tolerance_deg", "levels": [[0.1, 0.3]]}
    overrides = {
        "factors": [factor],
        "episodes": 4,
        "training_adjustments": 4,
        "training_stretch_adjustments": 2,
    }
    spec = small_spec(**overrides)
    studied = study.run_study(tmp_path / "study", spec, seed=2, jobs=1)
    spec_file = tmp_path / "spec.json"
    spec_file.write_text(json.dumps({**spec.to_json(), **overrides}))
    args = ["--spec", str(spec_file), "--sessions", "2", "--seed", "2", "--jobs", "1"]
    assert main(["sessions", "--out", str(tmp_path / "sessions"), *args]) == 0
    doc = json.loads((tmp_path / "sessions" / "results.json").read_text())
    (level,) = doc["levels"]
    first, second = level["sessions"]
    record = next(c for c in studied["conditions"] if c["field"] == "operator_tolerance_deg")
    assert first["std_ratio"] == record["std_ratio"] and first["n_pairs"] == 4
    models = [Path(s["model"]["model_path"]).read_text() for s in (first, second)]
    assert models[0] == Path(studied["models"][0]["model_path"]).read_text()
    assert models[0] != models[1] and second["n_pairs"] == 4
    section = "\n".join(_sessions_section(tmp_path / "sessions"))
    assert "From one training session to the next" in section
    assert "| 0.1-0.3 | 1 |" in section and "2 sessions, ratios" in section
    estimates = [first["std_ratio"]["estimate"], second["std_ratio"]["estimate"]]
    assert level["across_sessions"]["estimate"] == pytest.approx(np.mean(estimates))
    with pytest.raises(ValueError, match="2 to 11"):
        run_sessions(tmp_path / "x", spec, sessions=1)
    with pytest.raises(ValueError, match="no operator_tolerance_deg levels"):
        run_sessions(tmp_path / "x", small_spec(), sessions=2)
