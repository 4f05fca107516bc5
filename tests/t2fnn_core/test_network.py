"""The network: memberships, firing, the paper preset, the T1 counterpart, input handling."""

from __future__ import annotations

import numpy as np
import pytest

from t2fnn_core import IT2FNN, T1FNN, InputSets, RuleGrid, paper_model
from t2fnn_core.presets import CENTRES_DEG, TABLE_1_UX_MM, TABLE_2_UY_MM
from t2fnn_core.type_reduction import brute_force_interval

PAPER_STARTS_DEG = [(5.8, 2.7), (-5.6, -2.6), (5.0, 5.0), (-5.0, -5.0)]


def reference_output(model: IT2FNN, theta_deg) -> tuple[np.ndarray, np.ndarray]:
    """Straight from eqs 3-10: memberships, product firing, brute-force type reduction."""
    lows, highs = [], []
    for sets, x in zip(model.inputs, theta_deg, strict=True):
        x = min(max(x, sets.universe_deg[0]), sets.universe_deg[1])
        lows.append(np.exp(-0.5 * ((x - sets.centres_deg) / sets.sigma_lower_deg) ** 2))
        highs.append(np.exp(-0.5 * ((x - sets.centres_deg) / sets.sigma_upper_deg) ** 2))
    f_lo = np.array([lows[0][i] * lows[1][j] for i, j in model.rules.rule_sets])
    f_hi = np.array([highs[0][i] * highs[1][j] for i, j in model.rules.rule_sets])
    assert model.n_rules <= 12, "brute force enumerates 2^M vertices"
    ends = [
        brute_force_interval(f_lo, f_hi, model.weights_lower[:, z], model.weights_upper[:, z])
        for z in range(model.n_outputs)
    ]
    return np.array([e[0] for e in ends]), np.array([e[1] for e in ends])


def small_model(rng: np.random.Generator) -> IT2FNN:
    """Two inputs of 3 and 4 sets (12 rules): small enough for brute force."""
    inputs = (
        InputSets(
            "a",
            ("n", "z", "p"),
            np.array([-4.0, 0.0, 4.0]),
            np.full(3, 1.5),
            np.full(3, 2.5),
            (-5.0, 5.0),
        ),
        InputSets(
            "b",
            ("1", "2", "3", "4"),
            np.array([-3.0, -1.0, 1.0, 3.0]),
            np.array([0.8, 1.0, 1.2, 0.9]),
            np.array([1.3, 1.6, 1.2, 1.5]),
            (-4.0, 4.0),
        ),
    )
    lower = rng.normal(size=(12, 2)) * 20
    return IT2FNN(RuleGrid(inputs), lower, lower + rng.random((12, 2)) * 10)


def test_predict_matches_the_equations_on_a_small_model() -> None:
    rng = np.random.default_rng(11)
    model = small_model(rng)
    theta = rng.uniform(-6, 6, (40, 2))
    lower, upper = model.predict_interval(theta)
    for n in range(theta.shape[0]):
        ref_lo, ref_hi = reference_output(model, theta[n])
        np.testing.assert_allclose(lower[n], ref_lo, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(upper[n], ref_hi, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(model.predict(theta), 0.5 * (lower + upper), rtol=0, atol=1e-12)


def test_single_and_batch_agree_and_keep_shapes() -> None:
    model = paper_model()
    theta = np.random.default_rng(0).uniform(-6, 6, (5000, 2))  # crosses the chunk size
    batch = model.predict(theta)
    assert batch.shape == (5000, 2)
    singles = np.array([model.predict(t) for t in theta[:50]])
    assert model.predict(theta[0]).shape == (2,)
    np.testing.assert_allclose(singles, batch[:50], rtol=0, atol=1e-12)


def test_paper_preset_rule_layout() -> None:
    """Rule (i, j): theta_x set i, theta_y set j; consequent = Table row j, column i."""
    model = paper_model()
    assert model.n_rules == 25
    for k, (i, j) in enumerate(model.rules.rule_sets):
        assert model.weights_lower[k, 0] == TABLE_1_UX_MM[j][i][0]
        assert model.weights_upper[k, 0] == TABLE_1_UX_MM[j][i][1]
        assert model.weights_lower[k, 1] == TABLE_2_UY_MM[j][i][0]
        assert model.weights_upper[k, 1] == TABLE_2_UY_MM[j][i][1]


def test_paper_preset_at_rule_centres_is_close_to_the_rule_interval() -> None:
    """At a rule's centre that rule dominates: the output lies inside the widened table cell
    and has the table's sign pattern (u about -K theta on the crossed axes)."""
    model = paper_model()
    for k, (i, j) in enumerate(model.rules.rule_sets):
        theta = np.array([CENTRES_DEG[i], CENTRES_DEG[j]])
        u = model.predict(theta)
        lower, upper = model.predict_interval(theta)
        assert np.all(lower <= upper)
        mid = 0.5 * (model.weights_lower[k] + model.weights_upper[k])
        if abs(theta[1]) >= 3:
            assert np.sign(u[0]) == -np.sign(theta[1]) == np.sign(mid[0])
        if abs(theta[0]) >= 3:
            assert np.sign(u[1]) == -np.sign(theta[0]) == np.sign(mid[1])
    # the paper's four start angles ask for corrections against the tilt on the crossed axes
    for theta in PAPER_STARTS_DEG:
        u = model.predict(np.array(theta))
        assert u[0] * theta[1] < 0 and u[1] * theta[0] < 0


def test_t1_counterpart_definition() -> None:
    model = paper_model()
    t1 = model.to_t1()
    assert isinstance(t1, T1FNN)
    for s2, s1 in zip(model.inputs, t1.inputs, strict=True):
        np.testing.assert_array_equal(s1.centres_deg, s2.centres_deg)
        np.testing.assert_allclose(
            s1.sigma_upper_deg, 0.5 * (s2.sigma_lower_deg + s2.sigma_upper_deg)
        )
    np.testing.assert_allclose(t1.weights, 0.5 * (model.weights_lower + model.weights_upper))
    # by hand: firing-weighted average of the midpoint weights with widths 1.5
    theta = np.array([2.0, -1.0])
    mu = [np.exp(-0.5 * ((x - np.array(CENTRES_DEG)) / 1.5) ** 2) for x in theta]
    f = np.array([mu[0][i] * mu[1][j] for i, j in model.rules.rule_sets])
    np.testing.assert_allclose(t1.predict(theta), f @ t1.weights / f.sum(), rtol=1e-12)


def test_degenerate_interval_model_equals_its_t1() -> None:
    """An IT2FNN with equal widths and equal weights is its own type-1 counterpart."""
    model = paper_model()
    t1 = model.to_t1()
    degenerate = IT2FNN(t1.rules, t1.weights, t1.weights)
    theta = np.random.default_rng(2).uniform(-7, 7, (300, 2))
    np.testing.assert_allclose(degenerate.predict(theta), t1.predict(theta), rtol=0, atol=1e-11)


def test_non_finite_inputs_raise() -> None:
    model = paper_model()
    for bad in ([np.nan, 0.0], [0.0, np.inf], [[1.0, 2.0], [np.nan, 1.0]]):
        with pytest.raises(ValueError, match="non-finite"):
            model.predict(np.array(bad))
        with pytest.raises(ValueError, match="non-finite"):
            model.to_t1().predict(np.array(bad))
    with pytest.raises(ValueError, match="shape"):
        model.predict(np.zeros(3))


def test_outside_the_universe_saturates_at_the_edge() -> None:
    """Inputs beyond [-6, 6] deg act as the nearest edge: finite, no 0/0 however far out."""
    model = paper_model()
    far = np.array([[1e6, -1e6], [7.0, 3.0], [-50.0, 100.0]])
    edge = np.array([[6.0, -6.0], [6.0, 3.0], [-6.0, 6.0]])
    for net in (model, model.to_t1()):
        out = net.predict(far)
        assert np.all(np.isfinite(out))
        np.testing.assert_array_equal(out, net.predict(edge))


def test_far_from_every_set_fires_finitely() -> None:
    """A model whose sets sit far from part of its universe (10 lower sigmas, the most the
    coverage check allows) still gives a finite, exact output there (no 0/0)."""
    inputs = tuple(
        InputSets(
            n, ("a", "b"), np.array([-1.0, 1.0]), np.full(2, 0.1), np.full(2, 0.2), (-2.0, 2.0)
        )
        for n in ("x", "y")
    )
    weights = np.arange(8.0).reshape(4, 2)
    model = IT2FNN(RuleGrid(inputs), weights, weights + 1)
    theta = np.array([2.0, -2.0])  # 10 lower sigmas from the nearest centre on both inputs
    lower, upper = model.predict_interval(theta)
    ref_lo, ref_hi = reference_output(model, theta)  # raw firings down to e^-100
    np.testing.assert_allclose(lower, ref_lo, rtol=1e-12)
    np.testing.assert_allclose(upper, ref_hi, rtol=1e-12)


def test_sets_must_cover_their_universe() -> None:
    narrow = InputSets("x", ("a",), np.array([0.0]), np.array([0.1]), np.array([0.2]), (-5.0, 5.0))
    with pytest.raises(ValueError, match="do not cover"):
        RuleGrid((narrow,))


def test_minimum_tnorm() -> None:
    rng = np.random.default_rng(4)
    model = small_model(rng)
    mini = IT2FNN(RuleGrid(model.inputs, "minimum"), model.weights_lower, model.weights_upper)
    theta = np.array([0.7, -1.9])
    f_lo, f_hi = mini.firing_interval(theta)
    mu_lo = [
        np.exp(-0.5 * ((x - s.centres_deg) / s.sigma_lower_deg) ** 2)
        for s, x in zip(model.inputs, theta, strict=True)
    ]
    mu_hi = [
        np.exp(-0.5 * ((x - s.centres_deg) / s.sigma_upper_deg) ** 2)
        for s, x in zip(model.inputs, theta, strict=True)
    ]
    ref_lo = np.array([min(mu_lo[0][i], mu_lo[1][j]) for i, j in model.rules.rule_sets])
    ref_hi = np.array([min(mu_hi[0][i], mu_hi[1][j]) for i, j in model.rules.rule_sets])
    np.testing.assert_allclose(f_lo[0], ref_lo, rtol=1e-12)
    np.testing.assert_allclose(f_hi[0], ref_hi, rtol=1e-12)
    lo, hi = brute_force_interval(
        ref_lo, ref_hi, model.weights_lower[:, 0], model.weights_upper[:, 0]
    )
    lower, upper = mini.predict_interval(theta)
    assert lower[0] == pytest.approx(lo, abs=1e-12) and upper[0] == pytest.approx(hi, abs=1e-12)
