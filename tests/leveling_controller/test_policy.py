"""The pure policy: states, reasons, safety limits and the step it commands."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from leveling_controller import policy as policy_module
from leveling_controller.policy import (
    LevelingPolicy,
    PolicyConfig,
    State,
    load_inverse_model,
)
from t2fnn_core import IT2FNN, T1FNN, ModelFileError, paper_model

RATE_S = 0.05  # 20 Hz samples, one control step per sample


class CrossedGain:
    """Stand-in inverse model: u = -K theta on the crossed axes, interval +-1 mm."""

    def __init__(self, k_mm_per_deg: float = 10.0, bias_mm: tuple[float, float] = (0, 0)):
        self.k, self.bias = k_mm_per_deg, np.asarray(bias_mm, float)

    def predict_interval(self, theta_deg: object) -> tuple[np.ndarray, np.ndarray]:
        theta = np.asarray(theta_deg, float)
        u = -self.k * theta[::-1] + self.bias
        return u - 1.0, u + 1.0

    def predict(self, theta_deg: object) -> np.ndarray:
        lower, upper = self.predict_interval(theta_deg)
        return 0.5 * (lower + upper)


def feed(policy, theta, pos=(0.0, 0.0), t0=0.0, seconds=1.0):
    """Samples of a constant theta every RATE_S with a step each; returns the decisions."""
    out = []
    for k in range(round(seconds / RATE_S)):
        t = t0 + (k + 1) * RATE_S
        policy.add_sample(t, theta)
        out.append(policy.step(t, pos))
    return out


def test_holds_until_the_filter_is_warm_then_steps_a_fraction_of_the_change():
    cfg = PolicyConfig(step_fraction=0.1, warmup_s=0.25)
    p = LevelingPolicy(CrossedGain(10.0), cfg)
    assert p.step(0.0, (0, 0)).state is State.HOLD
    decisions = feed(p, (2.0, 1.0), pos=(0.01, -0.02), seconds=0.5)
    warm = [d.state is State.LEVELING for d in decisions]
    assert warm.index(True) == 5  # warmup_s after the first sample (0.05 s): at 0.30 s
    assert all(d.target_m is None for d in decisions[:5])
    last = decisions[-1]
    # u = (-10, -20) mm; a tenth of it ahead of the measured position.
    np.testing.assert_allclose(last.target_m, [0.01 - 0.001, -0.02 - 0.002])
    np.testing.assert_allclose(last.u_mm, [-10.0, -20.0])
    np.testing.assert_allclose(last.u_interval_mm[0], [-11.0, -21.0])
    assert "tilt" in last.reason


def test_output_at_zero_tilt_is_a_bias_and_is_removed_from_the_step():
    p = LevelingPolicy(CrossedGain(10.0, bias_mm=(-0.6, 0.2)), PolicyConfig(step_fraction=0.5))
    d = feed(p, (0.0, 1.0), seconds=0.5)[-1]
    np.testing.assert_allclose(d.u_mm, [-10.6, 0.2])  # the network's own output
    np.testing.assert_allclose(d.target_m, [-0.005, 0.0])


def test_level_band_has_hysteresis_and_leaving_it_resumes_leveling():
    p = LevelingPolicy(CrossedGain(), PolicyConfig(level_enter_deg=0.05, level_exit_deg=0.2))
    assert feed(p, (0.15, 0.0), seconds=0.5)[-1].state is State.LEVELING
    level = feed(p, (0.03, -0.04), t0=0.5, seconds=1.0)[-1]  # the window forgets 0.15
    assert level.state is State.LEVEL and level.target_m is None
    inside = feed(p, (0.15, -0.18), t0=1.5, seconds=1.0)
    assert {d.state for d in inside} == {State.LEVEL}
    assert all(d.target_m is None for d in inside)
    out = feed(p, (0.3, 0.0), t0=2.5, seconds=1.0)[-1]
    assert out.state is State.LEVELING and out.target_m is not None


def test_non_finite_samples_are_rejected_and_change_nothing():
    p = LevelingPolicy(CrossedGain())
    feed(p, (1.0, 1.0), seconds=0.5)
    before = p.step(0.5, (0, 0))
    for bad in ([math.nan, 0.0], [0.0, math.inf], "x", [1.0], None):
        assert p.add_sample(0.52, bad) is False
    assert p.rejected_samples == 5
    p.add_sample(0.55, (1.0, 1.0))
    d = p.step(0.55, (0, 0))
    assert d.state is State.LEVELING
    np.testing.assert_allclose(d.theta_filtered_deg, [1.0, 1.0])
    assert before.state is State.LEVELING


def test_stale_angle_holds_and_stops_at_the_current_position_then_resumes():
    p = LevelingPolicy(CrossedGain(), PolicyConfig(sample_timeout_s=0.5))
    feed(p, (3.0, 3.0), pos=(0.0, 0.0), seconds=1.0)
    # No samples for 0.6 s: HOLD once, with the stop command, then nothing.
    d = p.step(1.6, (-0.004, -0.005))
    assert d.state is State.HOLD and "no fresh angle" in d.reason
    np.testing.assert_allclose(d.target_m, [-0.004, -0.005])
    assert p.step(1.7, (-0.004, -0.005)).target_m is None
    back = feed(p, (3.0, 3.0), pos=(-0.004, -0.005), t0=1.7, seconds=0.5)
    assert back[0].state is State.HOLD and "filling" in back[0].reason
    assert back[-1].state is State.LEVELING and back[-1].target_m is not None


def test_missing_positions_hold_without_a_command_and_stop_once_they_are_known():
    p = LevelingPolicy(CrossedGain())
    feed(p, (3.0, 3.0), seconds=0.5)
    p.add_sample(0.55, (3.0, 3.0))
    d = p.step(0.55, None)
    assert d.state is State.HOLD and d.target_m is None and "unit positions" in d.reason
    p.add_sample(0.6, (3.0, 3.0))
    assert p.step(0.6, [math.nan, 0.0]).target_m is None
    p.add_sample(0.65, (3.0, 3.0))
    resumed = p.step(0.65, (0.001, 0.002))
    assert resumed.state is State.LEVELING  # positions back: no stale stop command first


def test_sustained_tilt_beyond_the_universe_faults_and_latches_until_re_enabled():
    p = LevelingPolicy(CrossedGain(), PolicyConfig(fault_limit_deg=6.0))
    feed(p, (5.5, 0.0), seconds=0.5)
    decisions = feed(p, (6.6, 0.0), pos=(0.01, 0.02), t0=0.5, seconds=1.0)
    faults = [d for d in decisions if d.state is State.FAULT]
    assert faults and "outside +-6 deg" in faults[0].reason
    np.testing.assert_allclose(faults[0].target_m, [0.01, 0.02])  # stop where they are
    # Back in range: still latched, no commands.
    calm = feed(p, (1.0, 0.0), t0=1.5, seconds=1.0)
    assert {d.state for d in calm} == {State.FAULT}
    assert all(d.target_m is None for d in calm)
    assert "was FAULT" in p.enable(True)
    after = feed(p, (1.0, 0.0), t0=2.5, seconds=0.5)
    assert after[0].state is State.HOLD and after[-1].state is State.LEVELING


def test_a_jolt_reading_past_the_limit_does_not_fault_an_in_range_start():
    # From a 5.8 deg rest the start-up rocking reads up to about 6.3 deg for a sample.
    p = LevelingPolicy(CrossedGain())
    thetas = [(5.8, 2.7)] * 10 + [(6.35, 2.9), (5.9, 2.7), (6.2, 2.8)] + [(5.8, 2.7)] * 10
    for k, theta in enumerate(thetas):
        t = (k + 1) * RATE_S
        p.add_sample(t, theta)
        assert p.step(t, (0, 0)).state is not State.FAULT


def test_an_impossible_sample_faults_at_once():
    p = LevelingPolicy(CrossedGain(), PolicyConfig(spike_limit_deg=9.0))
    feed(p, (1.0, 0.0), seconds=0.5)
    assert p.add_sample(0.55, (0.0, -12.0)) is False
    d = p.step(0.55, (0.003, 0.0))
    assert d.state is State.FAULT and "beyond +-9 deg" in d.reason
    np.testing.assert_allclose(d.target_m, [0.003, 0.0])


def test_disable_stops_and_enable_resumes():
    p = LevelingPolicy(CrossedGain())
    feed(p, (2.0, 2.0), seconds=0.5)
    assert "disabled" in p.enable(False)
    d = p.step(0.55, (0.002, 0.001))
    assert d.state is State.DISABLED
    np.testing.assert_allclose(d.target_m, [0.002, 0.001])
    assert all(x.target_m is None for x in feed(p, (2.0, 2.0), t0=0.55, seconds=0.5))
    p.enable(True)
    assert feed(p, (2.0, 2.0), t0=1.05, seconds=0.5)[-1].state is State.LEVELING
    assert "already enabled" in p.enable(True)


def test_disabled_at_start_sends_nothing():
    p = LevelingPolicy(CrossedGain(), enabled=False)
    decisions = feed(p, (3.0, 3.0), seconds=1.0)
    assert {d.state for d in decisions} == {State.DISABLED}
    assert all(d.target_m is None for d in decisions)


def test_targets_are_clipped_to_the_stroke_and_say_so():
    p = LevelingPolicy(CrossedGain(), PolicyConfig(step_fraction=1.0, unit_stroke_m=0.15))
    d = feed(p, (5.0, -5.0), pos=(0.149, -0.149), seconds=0.5)[-1]
    np.testing.assert_allclose(d.target_m, [0.15, -0.15])
    assert d.saturated and "clipped to the stroke" in d.reason


samples = st.one_of(
    st.none(),
    st.tuples(
        st.floats(allow_nan=True, allow_infinity=True, width=32),
        st.floats(allow_nan=True, allow_infinity=True, width=32),
    ),
    st.tuples(st.floats(-7, 7), st.floats(-7, 7)),
)
positions = st.one_of(
    st.none(), st.tuples(st.floats(-0.2, 0.2), st.floats(-0.2, 0.2)), st.just((math.nan, 0.0))
)


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(samples, positions, st.floats(0.001, 1.0)), max_size=60))
def test_never_commands_beyond_the_stroke_whatever_arrives(events):
    p = LevelingPolicy(paper_model(), PolicyConfig(step_fraction=1.0, unit_stroke_m=0.15))
    t = 0.0
    for sample, pos, dt in events:
        t += dt
        if sample is not None:
            p.add_sample(t, sample)
        d = p.step(t, pos)
        assert isinstance(d.state, State) and d.reason
        if d.target_m is not None:
            assert d.target_m.shape == (2,)
            assert np.all(np.isfinite(d.target_m)) and np.all(np.abs(d.target_m) <= 0.15)


@pytest.mark.parametrize(
    ("changes", "word"),
    [
        ({"step_fraction": 0.0}, "step_fraction"),
        ({"step_fraction": 1.5}, "step_fraction"),
        ({"filter_window_s": math.nan}, "filter_window_s"),
        ({"warmup_s": 1.0}, "warmup_s"),
        ({"level_enter_deg": 0.3}, "level_enter_deg"),
        ({"fault_limit_deg": 10.0}, "spike_limit_deg"),
        ({"unit_stroke_m": -1.0}, "unit_stroke_m"),
        ({"sample_timeout_s": True}, "sample_timeout_s"),
    ],
)
def test_config_validation_names_the_field(changes, word):
    with pytest.raises(ValueError, match=word):
        PolicyConfig(**changes)


def test_default_model_is_the_paper_preset_until_a_trained_one_ships(tmp_path, monkeypatch):
    monkeypatch.setattr(policy_module, "DEFAULT_MODEL_PATH", tmp_path / "none.json")
    t2 = load_inverse_model("", "t2fnn")
    assert isinstance(t2, IT2FNN)
    np.testing.assert_allclose(t2.predict([5.8, 2.7]), paper_model().predict([5.8, 2.7]))
    t1 = load_inverse_model(None, "t1fnn")
    assert isinstance(t1, T1FNN)
    np.testing.assert_allclose(t1.predict([5.8, 2.7]), paper_model().to_t1().predict([5.8, 2.7]))
    shipped = tmp_path / "trained.json"
    paper_model().with_weights(np.zeros((25, 2)), np.ones((25, 2)), note="stand-in").save(shipped)
    monkeypatch.setattr(policy_module, "DEFAULT_MODEL_PATH", shipped)
    np.testing.assert_allclose(load_inverse_model("", "t2fnn").predict([1.0, 1.0]), [0.5, 0.5])


def test_model_files_load_or_fail_with_a_one_line_reason(tmp_path):
    path = tmp_path / "m.json"
    paper_model().save(path)
    assert isinstance(load_inverse_model(path, "t2fnn"), IT2FNN)
    assert isinstance(load_inverse_model(str(path), "t1fnn"), T1FNN)
    t1_path = tmp_path / "t1.json"
    paper_model().to_t1().save(t1_path)
    assert isinstance(load_inverse_model(t1_path, "t1fnn"), T1FNN)
    with pytest.raises(ModelFileError, match="network t2fnn needs"):
        load_inverse_model(t1_path, "t2fnn")
    with pytest.raises(ModelFileError, match="no such model file"):
        load_inverse_model(tmp_path / "missing.json", "t2fnn")
    doc = json.loads(path.read_text())
    doc["weights_upper_mm"] = "oops"
    path.write_text(json.dumps(doc))
    with pytest.raises(ModelFileError, match="weights_upper_mm") as info:
        load_inverse_model(path, "t2fnn")
    assert "\n" not in str(info.value)
    with pytest.raises(ValueError, match="network must be one of"):
        load_inverse_model("", "t3fnn")
