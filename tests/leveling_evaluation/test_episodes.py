"""The episode interface: the batched engine equals the per-episode lockstep path, in any
grouping, and reaches the added uncertainties."""

from __future__ import annotations

import numpy as np
import pytest

from leveling_evaluation.episodes import EpisodeSpec, _reference_simulate, simulate
from leveling_evaluation.experiment.runs import RunSpec, run_one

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


def test_a_spec_gives_what_the_experiment_runner_gives() -> None:
    spec = EpisodeSpec("t2fnn", (5.8, 2.7), seed=3, noise_std_deg=0.05, duration_s=10.0)
    ref = run_one(RunSpec("t2fnn", (5.8, 2.7), 3, noise_std_deg=0.05, duration_s=10.0))
    got = simulate([spec])
    np.testing.assert_array_equal(got.t_s, ref.t_s)
    np.testing.assert_array_equal(got.true_deg[0], ref.true_deg)
    assert got.settle_s[0] == (np.inf if ref.settle_s is None else ref.settle_s)
    np.testing.assert_array_equal(got.final_true_deg[0], ref.final_true_deg)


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
    with pytest.raises(ValueError, match="network"):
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
