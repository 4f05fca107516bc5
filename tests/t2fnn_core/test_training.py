"""ILSE training (eqs 15-17) and batch least squares."""

from __future__ import annotations

import numpy as np
import pytest

from t2fnn_core import IT2FNN, paper_model, solve_batch_ls, train_ilse
from t2fnn_core.type_reduction import karnik_mendel

K_MM_PER_DEG = 10.0


def crossed_inverse(theta_deg: np.ndarray) -> np.ndarray:
    """A known inverse map of the rig's shape: u_x = -K theta_y, u_y = -K theta_x, mm."""
    return -K_MM_PER_DEG * theta_deg[:, ::-1]


def noisy_data(n: int = 492, noise_mm: float = 1.0, seed: int = 1):
    rng = np.random.default_rng(seed)
    theta = rng.uniform(-6, 6, (n, 2))
    return theta, crossed_inverse(theta) + rng.normal(0, noise_mm, (n, 2))


def zero_weights(model: IT2FNN) -> IT2FNN:
    zeros = np.zeros_like(model.weights_lower)
    return model.with_weights(zeros, zeros)


def test_ilse_with_lambda_one_and_fixed_switch_points_is_regularised_batch_ls() -> None:
    model = paper_model()
    theta, u = noisy_data(200)
    ilse = train_ilse(
        model,
        theta,
        u,
        forgetting=1.0,
        p0=100.0,
        fixed_switch_points=True,
        spread_sigmas=0.0,
    ).model
    batch = solve_batch_ls(zero_weights(model), theta, u, p0=100.0)
    np.testing.assert_allclose(ilse.weights_lower, batch.weights_lower, rtol=0, atol=1e-8)
    np.testing.assert_allclose(ilse.weights_upper, batch.weights_upper, rtol=0, atol=1e-8)
    # and the regularisation matters: plain least squares is a different solution
    plain = solve_batch_ls(zero_weights(model), theta, u, p0=None)
    assert np.abs(plain.weights_lower - batch.weights_lower).max() > 1e-6


def midpoint_output(model: IT2FNN, theta: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """sum_k (f_lower + f_upper)_k c_k / sum_k (f_lower + f_upper)_k, per output."""
    f_lo, f_hi = model.firing_interval(theta)
    f = (f_lo + f_hi)[0]
    return centre @ f / f.sum()


def reference_training(model: IT2FNN, theta, u, lam: float, eq16: str, theta_end, p0=100.0):
    """The method written out plainly: Karnik-Mendel switch points of the current intervals,
    textbook RLS on explicit covariances for the centres (targets less the half-widths'
    share), and half-widths = firing-weighted RMS of the explicit a-posteriori residuals
    against u plus the centres' correction at the stop reading."""
    n_rules, n_out = model.n_rules, model.n_outputs
    f_lo_all, f_hi_all = model.firing_interval(theta)
    centre = 0.5 * (model.weights_lower + model.weights_upper).T
    half = 0.5 * (model.weights_upper - model.weights_lower).T
    cov = [np.eye(n_rules) * p0 for _ in range(n_out)]
    support, squares = np.zeros((n_out, n_rules)), np.zeros((n_out, n_rules))
    for i in range(theta.shape[0]):
        for z in range(n_out):
            g = []
            for weights, right in ((centre[z] - half[z], False), (centre[z] + half[z], True)):
                _, switch = karnik_mendel(f_lo_all[i], f_hi_all[i], weights, right=right)
                order = np.argsort(weights, kind="stable")
                high = np.zeros(n_rules, bool)
                high[order[switch:] if right else order[:switch]] = True
                f = np.where(high, f_hi_all[i], f_lo_all[i])
                g.append(f / f.sum())
            q_c, q_s = 0.5 * (g[0] + g[1]), 0.5 * (g[1] - g[0])
            target = u[i, z] - q_s @ half[z]
            pq = cov[z] @ q_c
            gamma = 1.0 / (lam + q_c @ pq)
            centre[z] = centre[z] + gamma * pq * (target - q_c @ centre[z])
            cov[z] = cov[z] - gamma * np.outer(pq, pq)
            if eq16 == "exponential":
                cov[z] = cov[z] / lam
            missing = midpoint_output(model, theta_end[i : i + 1], centre[z : z + 1])
            missing -= midpoint_output(model, np.zeros((1, 2)), centre[z : z + 1])
            residual = target - q_c @ centre[z] + missing[0]
            support[z] += q_c
            squares[z] += q_c * residual**2
        half = np.sqrt(squares / support)
    return centre, half


@pytest.mark.parametrize("eq16", ["printed", "exponential"])
def test_training_equals_the_method_written_out(eq16: str) -> None:
    """From the paper's Tables 1-2 (distinct weights: w0 = 0 ties every weight, and which of
    equal weights fires high is arbitrary, though the output is not)."""
    model = paper_model()
    theta, u = noisy_data(120, noise_mm=2.0, seed=6)
    theta_end = np.random.default_rng(7).uniform(-0.5, 0.5, theta.shape)
    result = train_ilse(
        model,
        theta,
        u,
        forgetting=0.9,
        eq16=eq16,
        p_max=np.inf,
        initial_weights="model",
        theta_end_deg=theta_end,
    )
    centre, half = reference_training(model, theta, u, 0.9, eq16, theta_end)
    np.testing.assert_allclose(result.model.weights_lower, (centre - half).T, atol=1e-8)
    np.testing.assert_allclose(result.model.weights_upper, (centre + half).T, atol=1e-8)
    np.testing.assert_allclose(result.rule_support.sum(axis=0), 120.0, rtol=1e-12)


def test_ilse_recovers_a_known_inverse_map_from_noisy_data() -> None:
    theta, u = noisy_data(492, noise_mm=1.0)
    result = train_ilse(paper_model(), theta, u, forgetting=0.9, p0=100.0)
    grid = np.stack(np.meshgrid(np.linspace(-5, 5, 21), np.linspace(-5, 5, 21)), -1).reshape(-1, 2)
    error = result.model.predict(grid) - crossed_inverse(grid)
    rmse = np.sqrt(np.mean(np.sum(error**2, axis=1)))
    assert rmse < 3.0  # mm, against +-50 mm of output range and 1 mm of noise
    assert result.rmse_history[0] > 40.0  # w0 = 0 predicts nothing
    assert result.rmse_history[-1] < 2.5
    # more forgetting-free passes fit at least as well
    steady = train_ilse(paper_model(), theta, u, forgetting=1.0, passes=2)
    assert steady.rmse_history[-1] <= result.rmse_history[-1] + 0.5


def widths(result) -> np.ndarray:
    return result.model.weights_upper - result.model.weights_lower


@pytest.mark.parametrize("eq16", ["printed", "exponential"])
def test_intervals_are_never_inverted(eq16: str) -> None:
    """Not at the end and not at any step on the way (the old ends-by-least-squares crossed
    on this data set)."""
    theta, u = noisy_data(492, noise_mm=3.0, seed=4)
    result = train_ilse(paper_model(), theta, u, eq16=eq16)
    assert np.all(result.weight_history_lower <= result.weight_history_upper)
    assert np.all(widths(result) > 0.0)


def test_widths_carry_the_noise_of_the_data() -> None:
    """The half-width of a rule is the scatter of the targets where it fires: it grows with
    the noise, about one standard deviation, and is wide only where the data disagree."""
    medians = []
    for noise in (0.5, 2.0, 4.0, 8.0):
        theta, u = noisy_data(492, noise_mm=noise, seed=9)
        result = train_ilse(paper_model(), theta, u)
        medians.append(float(np.median(widths(result))))
        if noise >= 2.0:  # above the map's approximation error: width ~ 2 sigma
            assert 1.6 * noise < medians[-1] < 2.4 * noise, (noise, medians[-1])
    assert medians == sorted(medians)
    # noise only where theta_x > 0: the rules of theta_x PS/PB widen, NB/NS stay narrow
    rng = np.random.default_rng(10)
    theta = rng.uniform(-6, 6, (492, 2))
    u = crossed_inverse(theta) + rng.normal(0, 6.0, (492, 2)) * (theta[:, :1] > 0)
    w = widths(train_ilse(paper_model(), theta, u)).reshape(5, 5, 2)  # [theta_x set, theta_y set]
    assert w[3:].min() > 2.5 * w[:2].max()


def test_stopping_short_of_level_widens_the_intervals() -> None:
    """Pairs of an operator who stops short: u misses the exact change by the correction
    still needed at the stop reading. The fit alone cannot see that (the pairs are
    consistent); the stop readings make the widths grow with how far from level he stops."""
    rng = np.random.default_rng(11)
    theta = rng.uniform(-6, 6, (492, 2))
    exact = crossed_inverse(theta) + rng.normal(0, 1.0, (492, 2))
    medians, fit_only = [], []
    for tolerance_deg in (0.1, 0.5, 1.0):
        stop = rng.uniform(0, tolerance_deg, theta.shape) * np.sign(theta)  # short of level
        u = exact - crossed_inverse(stop)  # the operator's change leaves the tilt `stop`
        result = train_ilse(paper_model(), theta, u, theta_end_deg=stop)
        medians.append(float(np.median(widths(result))))
        fit_only.append(float(np.median(widths(train_ilse(paper_model(), theta, u)))))
    assert medians == sorted(medians) and medians[-1] > 2.0 * medians[0], medians
    assert all(m >= f for m, f in zip(medians, fit_only, strict=True))


def test_the_weight_history_settles() -> None:
    """Fig 6: both ends of every rule settle. Over each quarter of the pass an end moves
    less than over the one before (in the median over rules, relative to the final width),
    to under a third of the width in the last quarter, and every end moves less in the last
    quarter than in the first."""
    theta, u = noisy_data(492, noise_mm=3.0, seed=4)
    result = train_ilse(paper_model(), theta, u)
    for ends in (result.weight_history_lower, result.weight_history_upper):
        moves = [np.ptp(ends[k * 123 : (k + 1) * 123 + 1], axis=0) for k in range(4)]
        medians = [float(np.median(m / widths(result))) for m in moves]
        assert medians == sorted(medians, reverse=True) and medians[-1] < 0.33, medians
        assert np.all(moves[3] < moves[0])


def test_covariance_wind_up_is_bounded() -> None:
    """Data that excite only one corner: unexcited directions are divided by lambda at every
    step. Without the bound P grows by 0.9^-N; with it P stays at the prior's scale and the
    unexcited weights stay put."""
    rng = np.random.default_rng(2)
    theta = rng.uniform(4.5, 6.0, (492, 2))
    u = crossed_inverse(theta) + rng.normal(0, 0.5, (492, 2))
    guarded = train_ilse(paper_model(), theta, u, forgetting=0.9, p0=100.0, eq16="exponential")
    assert guarded.covariance_max_diag.max() <= 100.0 * (1 + 1e-9)
    assert np.all(np.isfinite(guarded.model.weights_upper))
    far = [k for k, (i, j) in enumerate(paper_model().rules.rule_sets) if i <= 1 and j <= 1]
    assert np.all(np.abs(guarded.model.weights_upper[far]) < 1.0)  # NB/NS corner never excited
    assert guarded.rmse_history[-1] < 1.5  # and the excited corner is fitted
    unguarded = train_ilse(
        paper_model(), theta[:200], u[:200], forgetting=0.9, eq16="exponential", p_max=np.inf
    )
    # eq 16 as printed never divides by lambda: P only shrinks, no bound needed
    printed = train_ilse(paper_model(), theta, u, forgetting=0.9, p_max=np.inf)
    assert printed.covariance_max_diag.max() <= 100.0
    assert unguarded.covariance_max_diag.max() > 1e10  # ~100 * 0.9^-200


def test_histories() -> None:
    theta, u = noisy_data(100)
    result = train_ilse(paper_model(), theta, u, passes=2, rmse_every=10)
    assert result.weight_history_lower.shape == (201, 25, 2)
    np.testing.assert_array_equal(result.weight_history_lower[0], 0.0)
    np.testing.assert_array_equal(result.weight_history_upper[-1], result.model.weights_upper)
    assert result.rmse_samples.tolist() == list(range(0, 201, 10))
    final = np.sqrt(np.sum((u - result.model.predict(theta)) ** 2) / 100)
    assert result.rmse_history[-1] == pytest.approx(final, rel=1e-12)
    assert result.covariance_max_diag.shape == (200, 2)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"forgetting": 0.0}, "forgetting"),
        ({"forgetting": 1.5}, "forgetting"),
        ({"p0": -1.0}, "p0"),
        ({"initial_weights": "random"}, "initial_weights"),
        ({"eq16": "inverse"}, "eq16"),
        ({"spread_sigmas": -1.0}, "spread_sigmas"),
    ],
)
def test_bad_training_arguments(kwargs, message) -> None:
    theta, u = noisy_data(10)
    with pytest.raises(ValueError, match=message):
        train_ilse(paper_model(), theta, u, **kwargs)


def test_bad_training_data() -> None:
    theta, u = noisy_data(10)
    with pytest.raises(ValueError, match="rows"):
        train_ilse(paper_model(), theta, u[:5])
    u[3, 1] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        train_ilse(paper_model(), theta, u)
    theta[0, 0] = np.inf
    with pytest.raises(ValueError, match="non-finite"):
        train_ilse(paper_model(), theta, noisy_data(10)[1])


def reference_rls(q_steps: np.ndarray, u: np.ndarray, lam: float, p0: float, p_max: float):
    """Textbook RLS with forgetting and the diagonal bound, on an explicit covariance."""
    n = q_steps.shape[1]
    w, cov = np.zeros(n), np.eye(n) * p0
    for q, target in zip(q_steps, u, strict=True):
        pq = cov @ q
        gamma = 1.0 / (lam + q @ pq)
        w = w + gamma * pq * (target - q @ w)
        cov = (cov - gamma * np.outer(pq, pq)) / lam
        s = np.sqrt(np.minimum(1.0, p_max / np.diag(cov)))
        cov = cov * np.outer(s, s)
    return w, np.diag(cov).max()


@pytest.mark.parametrize("lam", [0.9, 0.3])
def test_factored_covariance_equals_the_explicit_one(lam: float) -> None:
    """The diag(a) C diag(a) covariance gives the textbook RLS, also over long runs with
    strong forgetting (where the factors must be folded back to stay in range)."""
    from t2fnn_core.training import _Covariance

    rng = np.random.default_rng(8)
    steps, n = 1500, 6
    q = rng.random((steps, 1, n)) * (rng.random((steps, 1, n)) < 0.5)  # some directions idle
    u = rng.normal(size=(steps, 1))
    cov = _Covariance(1, n, 100.0, lam)
    w = np.zeros((1, n))
    for i in range(steps):
        max_diag, mended, _ = cov.update(w, q[i], u[i], lam, 100.0)
        assert not mended
    w_ref, max_ref = reference_rls(q[:, 0], u[:, 0], lam, 100.0, 100.0)
    np.testing.assert_allclose(w[0], w_ref, rtol=1e-7, atol=1e-9)
    assert max_diag[0] == pytest.approx(max_ref, rel=1e-9)
    assert np.isfinite(cov.a).all() and cov.a.max() <= 1e200
