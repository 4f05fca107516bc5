"""PolicyBatch: each row decides as a LevelingPolicy fed the same samples alone."""

from __future__ import annotations

import math

import numpy as np

from leveling_controller.policy import STATES, LevelingPolicy, PolicyBatch, PolicyConfig
from t2fnn_core import paper_model


def test_rows_decide_as_the_same_policies_alone() -> None:
    models = [paper_model(), paper_model().to_t1()]
    configs = [
        PolicyConfig(),
        PolicyConfig(step_fraction=0.3, filter_window_s=0.3, warmup_s=0.2),
        PolicyConfig(sample_timeout_s=0.3),
        PolicyConfig(fault_limit_deg=3.0, spike_limit_deg=4.0),
    ]
    index = [0, 1, 0, 1]
    batch = PolicyBatch(models, configs, index)
    alone = [LevelingPolicy(models[m], c) for m, c in zip(index, configs, strict=True)]
    rng = np.random.default_rng(1)
    pos = np.zeros((4, 2))
    states = set()
    for k in range(1, 400):
        t = k * 0.02
        theta = rng.normal(0.0, 0.05, (4, 2)) + np.array([2.0, -1.0]) * math.exp(-t / 3)
        present = np.full(4, k % 2 == 0)
        present[2] &= not 100 <= k < 130  # a gap: row 2 goes stale
        if k == 200:
            theta[3] = [5.0, 0.0]  # a spike beyond row 3's limit
        if k == 250:
            theta[1] = [math.nan, 0.0]  # rejected
        batch.add_samples(t, theta, present)
        for i, p in enumerate(alone):
            if present[i]:
                p.add_sample(t, theta[i])
        d = batch.step(t, pos, np.ones(4, dtype=bool))
        for i, p in enumerate(alone):
            one = p.step(t, pos[i])
            assert STATES[d.state[i]] is one.state
            if one.target_m is None:
                assert np.all(np.isnan(d.target_m[i]))
            else:
                np.testing.assert_allclose(d.target_m[i], one.target_m, rtol=0, atol=1e-15)
            states.add(one.state)
        pos = np.where(np.isnan(d.target_m), pos, d.target_m)
    assert {str(s) for s in states} >= {"HOLD", "LEVELING", "FAULT"}
    assert batch.rejected_samples.tolist() == [p.rejected_samples for p in alone]
