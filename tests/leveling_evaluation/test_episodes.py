"""The episode interface: the batched engine equals the per-episode lockstep path, in any
grouping, and reaches the added uncertainties."""

from __future__ import annotations

import numpy as np
import pytest

from angle_sensor_sim.model import Inclinometer
from cable_rig_sim.engines import make_rig
from cable_rig_sim.params import RigParams
from leveling_controller.policy import Decision, State
from leveling_evaluation.baseline import CrossedPI, PIConfig
from leveling_evaluation.episodes import EpisodeSpec, _reference_simulate, network, simulate
from leveling_evaluation.experiment.runs import CHUNK_RUNS, RunSpec, run_all, run_one
from leveling_evaluation.lockstep import run_episode, run_loop

pytestmark = pytest.mark.slow  # closed-loop episodes

# Rows of one batch differ from the same episodes run alone only by the rounding of the
# network's matrix products over a batch (about 1e-13 deg).
ROUNDING_DEG = 1e-9


def mixed_specs(duration_s: float = 8.0) -> list[EpisodeSpec]:
    """Paired episodes that differ in everything a study varies."""
    return [
        EpisodeSpec(
            net,
            (4.0 - 2 * s, -3.0 + s),
            seed=s,
            payload_mass_kg=30.0 + 10 * s,
            cog_depth_m=0.15 + 0.1 * s,
            noise_std_deg=0.02 + 0.02 * s,
            bias_deg=(0.05 * s, -0.05 * s),
            wind_force_std_n=2.0 * s,
            duration_s=duration_s,
            unit_backlash_mm=0.3 * s,
            drift_deg_per_sqrt_s=0.002 * s,
            misalignment_deg=(0.1 * s, 0.0, 0.0),
        )
        for s in range(3)
        for net in ("t2fnn", "t1fnn")
    ]


def test_a_run_gives_what_the_per_episode_lockstep_path_gives() -> None:
    """run_one (the paper protocol's and the sweep's runner, on the batched engine) against
    one lockstep episode: the same trajectory, settling (true and measured) and travel."""
    run = RunSpec("t2fnn", (5.8, 2.7), 3, noise_std_deg=0.05, duration_s=10.0)
    got = run_one(run)
    ref = run_episode(network("", "t2fnn"), run.episode().episode_config())
    every = round(0.1 / ref.t_s[0])
    np.testing.assert_array_equal(got.t_s, ref.t_s[every - 1 :: every])
    np.testing.assert_array_equal(got.true_deg, ref.true_deg[every - 1 :: every])
    np.testing.assert_array_equal(got.unit_pos_mm, ref.unit_pos_m[every - 1 :: every] * 1e3)
    assert got.settle_s == ref.settling_time_s() and got.settle_s is not None
    assert got.settle_measured_s == ref.settling_time_s(measured=True)
    assert got.settle_measured_s is not None and got.settle_measured_s != got.settle_s
    travel_m = np.max(np.abs(ref.unit_pos_m[-1] - ref.unit_pos_m[0]))
    speed_mps = RigParams().unit_speed_limit_mps
    assert got.travel_floor_s == travel_m / speed_mps and got.travel_floor_s > 1.0
    assert got.final_true_deg == tuple(ref.final_true_deg)


class ScalarPI:
    """The baseline as one controller of plain Python and numpy, written apart from
    baseline.CrossedPI: the brute-force reference of its arrays."""

    def __init__(self, config: PIConfig | None = None) -> None:
        self.cfg = config or PIConfig()
        self.samples: list[tuple[float, np.ndarray]] = []
        self.start_s = 0.0
        self.integral_mm: np.ndarray | None = None
        self.last_s = 0.0
        self.fault = False
        self.fresh = False

    def add_sample(self, t_s: float, theta_deg: object) -> bool:
        theta = np.asarray(theta_deg, dtype=float)
        if not np.all(np.isfinite(theta)) or self.fault:
            return False
        if not self.samples:
            self.start_s = t_s
        window = self.cfg.filter_window_s
        self.samples = [(t, v) for t, v in self.samples if t > t_s - window + 1e-9]
        self.samples.append((t_s, theta))
        self.fresh = True
        return True

    def step(self, t_s: float, unit_pos_m: object) -> Decision:
        cfg = self.cfg
        pos_mm = np.asarray(unit_pos_m, dtype=float) * 1e3
        warm = self.samples and t_s - self.start_s >= cfg.filter_window_s - 1e-9
        if self.fault or not self.fresh or not warm:
            return Decision(None, State.HOLD, "waiting")
        self.fresh = False
        theta = np.mean([v for _, v in self.samples], axis=0)
        if np.max(np.abs(theta)) > cfg.fault_limit_deg:
            self.fault = True
            return Decision(pos_mm * 1e-3, State.FAULT, "tilt outside the range")
        if self.integral_mm is None:
            self.integral_mm, self.last_s = pos_mm.copy(), t_s
        dt, self.last_s = t_s - self.last_s, t_s
        error = theta[::-1]
        self.integral_mm = self.integral_mm - cfg.ki_mm_per_deg_s * error * dt
        lead = cfg.speed_limit_mm_s * cfg.lead_s
        wanted = self.integral_mm - cfg.kp_mm_per_deg * error
        limited = np.clip(
            np.clip(wanted, pos_mm - lead, pos_mm + lead), -cfg.stroke_mm, cfg.stroke_mm
        )
        self.integral_mm = limited + cfg.kp_mm_per_deg * error
        return Decision(limited * 1e-3, State.LEVELING, "PI")


def test_the_baseline_on_the_batched_engine_equals_a_plain_reference() -> None:
    """The PI rows of a batch against the scalar reference in the per-episode loop, and
    against themselves in another batch (PI rows share no arithmetic: bit for bit)."""
    specs = [
        EpisodeSpec("pi", (5.8, 2.7), seed=1, duration_s=12.0),
        EpisodeSpec("pi", (-4.0, 3.0), seed=2, payload_mass_kg=30.0, duration_s=12.0),
        EpisodeSpec("t2fnn", (-4.0, 3.0), seed=2, payload_mass_kg=30.0, duration_s=12.0),
    ]
    batched = simulate(specs)
    for i in (0, 1):
        c = specs[i].episode_config()
        ref = run_loop(
            make_rig(c.engine, c.rig, c.seed),
            Inclinometer(c.sensor, seed=c.seed),
            ScalarPI(),
            c.duration_s,
            c.physics_dt_s,
            c.control_rate_hz,
        )
        every = round(0.1 / c.physics_dt_s)
        # The means are summed in another order: equal to rounding, which the loop damps.
        np.testing.assert_allclose(
            batched.true_deg[i], ref.true_deg[every - 1 :: every], rtol=0, atol=ROUNDING_DEG
        )
        assert batched.settle_s[i] == ref.settling_time_s() <= 12.0
        alone = simulate(specs[i : i + 1])
        np.testing.assert_array_equal(alone.true_deg[0], batched.true_deg[i])
    # The same payload and seed, another controller: another trajectory.
    assert np.abs(batched.true_deg[1] - batched.true_deg[2]).max() > 0.05


def test_the_baseline_rows_equal_the_plain_reference_on_any_inputs() -> None:
    """Controller against controller, no plant: random samples (some missing, some NaN,
    one row's beyond 6 deg for a while), unit positions near the stroke ends and a
    proportional term, so the lead and stroke clips, the back-calculation and the fault
    latch all act."""
    rng = np.random.default_rng(7)
    config = PIConfig(kp_mm_per_deg=1.5, stroke_mm=20.0)
    n = 6
    batch = CrossedPI(n, config)
    refs = [ScalarPI(config) for _ in range(n)]
    pos_m = rng.uniform(-0.025, 0.025, (n, 2))
    acted = {"lead": 0, "stroke": 0, "fault": 0}
    for k in range(1, 400):
        t_s = 0.02 * k
        if k % 2 == 0:
            theta = rng.normal(0.0, 2.5, (n, 2))
            theta[rng.random(n) < 0.1, 0] = np.nan
            if 200 <= k < 240:
                theta[0] = 8.0  # row 0 tilts past 6 deg for 0.8 s: it latches
            present = rng.random(n) < 0.9
            used = batch.add_samples(t_s, theta, present)
            for i in np.flatnonzero(present):
                assert refs[i].add_sample(t_s, theta[i]) == used[i]
        got = batch.step(t_s, pos_m, np.ones(n, dtype=bool)).target_m
        for i, ref in enumerate(refs):
            want = ref.step(t_s, pos_m[i]).target_m
            if want is None:
                assert np.isnan(got[i]).all()
                continue
            np.testing.assert_allclose(got[i], want, rtol=0, atol=1e-15)
            acted["fault"] += ref.fault
            acted["stroke"] += bool(np.any(np.abs(want) >= 0.02 - 1e-15))
            acted["lead"] += bool(np.any(np.abs(want - pos_m[i]) >= 0.01 - 1e-15))
        pos_m = np.clip(pos_m + rng.normal(0.0, 0.002, (n, 2)), -0.025, 0.025)
    assert all(count > 0 for count in acted.values()), acted


def test_the_baseline_latches_a_fault_and_rejects_bad_samples() -> None:
    pi = CrossedPI(3)
    theta = np.array([[7.0, 0.0], [1.0, -1.0], [np.nan, 0.0]])
    used = pi.add_samples(0.0, theta, np.ones(3, dtype=bool))
    assert used.tolist() == [True, True, False]
    pos = np.array([[0.01, 0.0], [0.0, 0.02], [0.0, 0.0]])
    for t in (0.1, 0.2, 0.3, 0.4):  # warming up: no command
        assert np.isnan(pi.step(t, pos, np.ones(3, dtype=bool)).target_m).all()
    pi.add_samples(0.5, theta, np.ones(3, dtype=bool))
    target = pi.step(0.5, pos, np.ones(3, dtype=bool)).target_m
    np.testing.assert_allclose(target[0], pos[0])  # beyond 6 deg: stop where it is
    np.testing.assert_allclose(target[1], pos[1])  # first step: the integrator starts there
    assert np.isnan(target[2]).all()  # no usable sample yet
    only_first = np.array([True, False, False])
    assert not pi.add_samples(0.6, np.zeros((3, 2)), only_first).any()  # latched
    pi.add_samples(0.7, theta, np.ones(3, dtype=bool))
    later = pi.step(0.7, pos, np.ones(3, dtype=bool)).target_m
    assert np.isnan(later[0]).all()
    # 0.2 s of the integral of (theta_y, theta_x) = (-1, 1) deg at 5 mm/(deg s): +1, -1 mm.
    np.testing.assert_allclose(later[1], pos[1] + [0.001, -0.001])


def test_the_runner_puts_every_run_back_in_its_place() -> None:
    """run_all over two processes and more batches than one, two durations interleaved:
    each result is its own spec's, equal to it run alone (to the network's rounding)."""
    specs = [
        RunSpec(c, (3.0 - 0.1 * i, 1.0), i, duration_s=(4.0, 3.0)[i % 2])
        for i, c in enumerate(["t2fnn", "pi", "t1fnn"] * 15)
    ]
    assert len(specs) // 2 > CHUNK_RUNS  # each duration in two batches
    results = run_all(specs, jobs=2, label="test")
    assert [r.spec for r in results] == specs
    for r in results[::5]:
        alone = run_one(r.spec)
        assert len(r.t_s) == round(10 * r.spec.duration_s)
        np.testing.assert_allclose(r.true_deg, alone.true_deg, rtol=0, atol=ROUNDING_DEG)


def test_a_batched_episode_equals_the_same_episode_run_alone() -> None:
    specs = mixed_specs()
    batched = simulate(specs)
    alone = _reference_simulate(specs)  # one lockstep episode (CableRig, ...) each
    np.testing.assert_array_equal(batched.t_s, alone.t_s)
    np.testing.assert_allclose(batched.true_deg, alone.true_deg, rtol=0, atol=ROUNDING_DEG)
    np.testing.assert_array_equal(batched.settle_s, alone.settle_s)
    assert np.all(np.isfinite(batched.settle_s))  # the episodes do level
    # A batch of one is the single-episode path itself: bit for bit.
    one = simulate(specs[3:4])
    np.testing.assert_array_equal(one.true_deg[0], alone.true_deg[3])


def test_results_do_not_depend_on_how_the_specs_are_grouped() -> None:
    specs = mixed_specs()
    whole = simulate(specs)
    parts = [simulate(specs[:1]), simulate(specs[1:4]), simulate(specs[4:])]
    split = np.concatenate([p.true_deg for p in parts])
    np.testing.assert_allclose(whole.true_deg, split, rtol=0, atol=ROUNDING_DEG)
    np.testing.assert_array_equal(whole.settle_s, np.concatenate([p.settle_s for p in parts]))
    again = simulate(specs)
    np.testing.assert_array_equal(whole.true_deg, again.true_deg)  # same batch: same bits


def test_the_added_uncertainties_reach_the_episode() -> None:
    base = EpisodeSpec("t2fnn", (3.0, -2.0), seed=1, duration_s=6.0)
    variants = [
        EpisodeSpec("t2fnn", (3.0, -2.0), seed=1, duration_s=6.0, unit_backlash_mm=2.0),
        EpisodeSpec("t2fnn", (3.0, -2.0), seed=1, duration_s=6.0, drift_deg_per_sqrt_s=0.05),
        EpisodeSpec("t2fnn", (3.0, -2.0), seed=1, duration_s=6.0, misalignment_deg=(1, 0, 0)),
    ]
    result = simulate([base, *variants])
    for i in range(1, 4):
        assert np.abs(result.true_deg[i] - result.true_deg[0]).max() > 0.01


def test_bad_specs_are_refused() -> None:
    with pytest.raises(ValueError, match="controller"):
        EpisodeSpec("pid", (1.0, 1.0))
    with pytest.raises(ValueError, match="duration_s"):
        simulate([EpisodeSpec("t2fnn", (1.0, 1.0)), EpisodeSpec("t2fnn", (1.0, 1.0), duration_s=5)])
    with pytest.raises(ValueError, match="unit_backlash_mm"):
        simulate([EpisodeSpec("t2fnn", (1.0, 1.0), unit_backlash_mm=-1.0)])


def test_on_mujoco_a_batched_episode_equals_it_alone_and_engines_mix_in_one_call() -> None:
    """MuJoCo rows equal the same episodes alone (one MujocoRig each); a call may mix engines,
    and a row of equal params but another seed (a replica of the first rig) has its own gusts."""
    base = dict(initial_deg=(5.8, 2.7), duration_s=3.0, wind_force_std_n=1.5)
    specs = [
        EpisodeSpec("t2fnn", seed=1, engine="mujoco", unit_backlash_mm=0.5, **base),
        EpisodeSpec("t1fnn", seed=2, engine="mujoco", **base),
        EpisodeSpec("t2fnn", seed=1, **base),
        EpisodeSpec("t1fnn", seed=1, engine="mujoco", **base),
    ]
    batched = simulate(specs)
    alone = _reference_simulate(specs)
    np.testing.assert_allclose(batched.true_deg, alone.true_deg, rtol=0, atol=ROUNDING_DEG)
    # The engine reaches the episode: the same spec on the two engines is two trajectories
    # that agree to a small fraction of the 0.2 deg band (docs/rig.md, "Two engines").
    gap = np.abs(batched.true_deg[0] - batched.true_deg[2])
    assert 1e-6 < gap.max() < 0.1
    # Another seed is another gust stream, though the rig was copied from the first row's.
    assert not np.array_equal(batched.true_deg[1], batched.true_deg[3])


def test_an_unknown_engine_is_refused() -> None:
    with pytest.raises(ValueError, match="engine must be one of native, mujoco"):
        simulate([EpisodeSpec("t2fnn", (1.0, 1.0), engine="bullet")])
