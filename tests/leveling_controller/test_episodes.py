"""The episode interface: a spec runs as the lockstep runner runs it, in any grouping."""

from __future__ import annotations

import numpy as np
import pytest

from leveling_controller.evaluation.episodes import EpisodeSpec, simulate
from leveling_controller.evaluation.experiment.runs import RunSpec, run_one

pytestmark = pytest.mark.slow  # closed-loop episodes


def test_a_spec_gives_what_the_experiment_runner_gives() -> None:
    spec = EpisodeSpec("t2fnn", (5.8, 2.7), seed=3, noise_std_deg=0.05, duration_s=10.0)
    ref = run_one(RunSpec("t2fnn", (5.8, 2.7), 3, noise_std_deg=0.05, duration_s=10.0))
    got = simulate([spec])
    np.testing.assert_array_equal(got.t_s, ref.t_s)
    np.testing.assert_array_equal(got.true_deg[0], ref.true_deg)
    assert got.settle_s[0] == (np.inf if ref.settle_s is None else ref.settle_s)
    np.testing.assert_array_equal(got.final_true_deg[0], ref.final_true_deg)


def test_results_do_not_depend_on_how_the_specs_are_grouped() -> None:
    specs = [
        EpisodeSpec(net, (4.0, -3.0), seed=s, payload_mass_kg=30.0 + 10 * s, duration_s=8.0)
        for s in range(2)
        for net in ("t2fnn", "t1fnn")
    ]
    whole = simulate(specs)
    parts = [simulate(specs[:1]), simulate(specs[1:])]
    np.testing.assert_array_equal(whole.true_deg, np.concatenate([p.true_deg for p in parts]))
    np.testing.assert_array_equal(whole.settle_s, np.concatenate([p.settle_s for p in parts]))


def test_bad_specs_are_refused() -> None:
    with pytest.raises(ValueError, match="network"):
        EpisodeSpec("pid", (1.0, 1.0))
    with pytest.raises(ValueError, match="duration_s"):
        simulate([EpisodeSpec("t2fnn", (1.0, 1.0)), EpisodeSpec("t2fnn", (1.0, 1.0), duration_s=5)])
