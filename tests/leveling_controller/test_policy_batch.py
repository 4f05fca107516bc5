"""PolicyBatch: each row decides as a LevelingPolicy fed the same samples alone."""

from __future__ import annotations

import math

import numpy as np

from leveling_controller.policy import (
    STATES,
    BatchDecision,
    Decision,
    LevelingPolicy,
    PolicyBatch,
    PolicyConfig,
)
from t2fnn_core import paper_model


def _assert_row_decides_as(d: BatchDecision, i: int, one: Decision) -> None:
    """Row i of a batch's decision is the decision of the policy alone."""
    assert STATES[d.state[i]] is one.state
    if one.target_m is None:
        assert np.all(np.isnan(d.target_m[i]))
    else:
        np.testing.assert_allclose(d.target_m[i], one.target_m, rtol=0, atol=1e-15)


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
            _assert_row_decides_as(d, i, one)
            states.add(one.state)
        pos = np.where(np.isnan(d.target_m), pos, d.target_m)
    assert {str(s) for s in states} >= {"HOLD", "LEVELING", "FAULT"}
    assert batch.rejected_samples.tolist() == [p.rejected_samples for p in alone]


def test_rows_stepped_on_their_own_samples_decide_as_alone() -> None:
    """The loops step every row on the timer and a row also when its own sample arrives
    (``rows``): each row then decides as a policy alone stepped at the same times."""
    model = paper_model()
    configs = [PolicyConfig(), PolicyConfig(sample_timeout_s=0.1), PolicyConfig(warmup_s=0.1)]
    every_ms = [50, 30, 70]  # each row's sensor period: off the 20 ms timer's grid
    batch = PolicyBatch([model], configs, period_s=0.02)
    alone = [LevelingPolicy(model, c, period_s=0.02) for c in configs]
    rng = np.random.default_rng(2)
    pos = np.zeros((3, 2))
    decided = [0, 0, 0]
    reasons: list[str] = []
    for ms in range(10, 4000, 10):
        t = ms * 1e-3
        theta = rng.normal(0.0, 0.05, (3, 2)) + np.array([2.0, -1.0]) * math.exp(-t / 3)
        present = np.array([ms % e == 0 for e in every_ms])
        present[1] &= not 1000 <= ms < 1300  # a gap: row 1 goes stale between samples
        tick = ms % 20 == 0
        batch.add_samples(t, theta, present)
        if not (tick or present.any()):
            continue
        d = batch.step(t, pos, np.ones(3, dtype=bool), None if tick else present)
        for i, p in enumerate(alone):
            if present[i]:
                p.add_sample(t, theta[i])
            if not (tick or present[i]):
                assert np.all(np.isnan(d.target_m[i])) and not d.reason_set[i]
                continue
            one = p.step(t, pos[i])
            _assert_row_decides_as(d, i, one)
            decided[i] += one.u_mm is not None
            if i == 1:
                reasons.append(one.reason)
        pos = np.where(np.isnan(d.target_m), pos, d.target_m)
    assert min(decided) > 20
    assert "no fresh angle sample" in " ".join(reasons)  # row 1 went stale in its gap


def _decisions_ms(sample_ms: list[float], period_s: float = 0.02) -> list[float]:
    """When a policy stepped on every sample (as the node is) decides, ms."""
    p = LevelingPolicy(paper_model(), PolicyConfig(warmup_s=0.1), period_s=period_s)
    at_ms = []
    for ms in sample_ms:
        p.add_sample(ms * 1e-3, (2.0, -1.0))
        if p.step(ms * 1e-3, (0.0, 0.0)).u_mm is not None:
            at_ms.append(ms)
    return at_ms


def test_decisions_follow_the_samples_at_most_one_per_period_on_average() -> None:
    """Stepped on every sample with a 20 ms period: a 20 Hz sensor is decided on at every
    sample; a 200 Hz one every 20 ms (the first two 10 ms apart, never closer than half a
    period); a 50 Hz one with +-4 ms of jitter at every sample, not on the timer's beat."""
    slow = _decisions_ms(list(range(50, 3000, 50)))
    assert len(slow) > 50 and set(np.diff(slow).tolist()) == {50}
    fast = _decisions_ms(list(range(5, 3000, 5)))
    gaps = np.diff(fast)
    assert gaps.min() >= 10 and set(gaps[1:].tolist()) == {20}
    assert len(fast) <= (fast[-1] - fast[0]) / 20 + 2  # one per period on average
    rng = np.random.default_rng(3)
    jittered = [20.0 * k + rng.uniform(-4.0, 4.0) for k in range(1, 150)]
    warm = [ms for ms in jittered if ms - jittered[0] >= 100.0 - 1e-6]
    assert _decisions_ms(jittered) == warm  # every sample once the filter is warm


def test_a_step_without_a_new_sample_decides_nothing_and_time_back_lifts_the_limit() -> None:
    p = LevelingPolicy(paper_model(), PolicyConfig(warmup_s=0.1), period_s=0.02)
    for ms in range(0, 200, 50):
        p.add_sample(ms * 1e-3, (2.0, -1.0))
        p.step(ms * 1e-3, (0.0, 0.0))
    p.add_sample(0.155, (2.0, -1.0))  # 5 ms after the decision at 150 ms: averaged only
    assert p.step(0.155, (0.0, 0.0)).u_mm is None
    assert p.step(0.17, (0.0, 0.0)).u_mm is None  # the timer's step: nothing new
    p.add_sample(0.175, (2.0, -1.0))
    assert p.step(0.175, (0.0, 0.0)).u_mm is not None
    # Time going back (a simulation reset) does not block decisions.
    for ms in (20, 70, 120):  # the filter starts again at 20 ms, warm at 120 ms
        p.add_sample(ms * 1e-3, (2.0, -1.0))
    assert p.step(0.12, (0.0, 0.0)).u_mm is not None


def test_a_decision_keeps_its_own_arrays_when_later_steps_change_state() -> None:
    # A step that decides nothing shares read-only arrays; a later trip or step must not
    # change what an earlier decision says.
    batch = PolicyBatch(
        [paper_model()], [PolicyConfig(fault_limit_deg=3.0, spike_limit_deg=4.0)] * 2, period_s=0.02
    )
    pos, ok = np.zeros((2, 2)), np.ones(2, dtype=bool)
    first = batch.step(0.0, pos, ok)  # no samples yet: both rows WAITING, reasons set
    kept = first.reason_set.copy(), first.state.copy(), first.u_mm.copy()
    quiet = batch.step(0.01, pos, ok, np.zeros(2, dtype=bool))  # no row stepped: none set
    batch.add_samples(0.02, np.array([[5.0, 0.0], [0.5, 0.0]]), np.ones(2, dtype=bool))
    later = batch.step(0.02, pos, ok)
    assert STATES[later.state[0]].name == "FAULT"  # tripped in add_samples
    for now, before in zip((first.reason_set, first.state, first.u_mm), kept, strict=True):
        np.testing.assert_array_equal(now, before)
    assert not quiet.reason_set.any() and not quiet.reason_set.flags.writeable
