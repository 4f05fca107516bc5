"""Learning the consequent interval weights: ILSE (eqs 15-17) for the centres, residual spreads
for the widths, and batch least squares for reference.

The output of every interval end is linear in the weights once the switch points are known
(eq 11): u_z = q_z . w_z with w_z = [w_lower; w_upper] and q_z = [g~, h~] / 2. The paper fits
all 2M numbers to the targets by ILSE. But g~ and h~ differ only where the firing intervals
are wide, so the regressors of a rule's two ends are nearly collinear: the data determine
the midpoint of an interval and hardly its width, which least squares then sets by chance
(ends drifting apart in opposite directions, or crossing, lower > upper). We write each
interval as centre c -+ half-width s instead: u = q_c . c + q_s . s with q_c = (g~ + h~) / 2
and q_s = (h~ - g~) / 2, and

* **centres by ILSE** (eqs 15-17, one covariance per output, switch points from the current
  weights at every step): what the least-squares criterion (eqs 12-14) does determine;
* **half-widths from the data's spread**: s_k = ``spread_sigmas`` times the RMS of the
  a-posteriori residuals u - u_hat of the samples so far, each weighted by how much rule k
  fired for it (its normalised firing q_c). A rule's interval then spans the scatter of the
  adjustments in its region: wide where the operator's adjustments disagree (sloppier
  operators, noisier readings, payloads that need different corrections at one angle),
  narrow where they agree. s >= 0 at every step, so no interval is ever inverted.
  A pair's u is what the operator did, not what levels the payload exactly: a sloppy
  operator stops short, and the fit cannot see that (the rule of thumb makes such data
  consistent, just wrong). Where the reading at which the adjustment was called level is
  known (``theta_end_deg``, the bag's end rest), the residual is taken against the exact
  change instead, u plus the correction the current centres give at that reading (their
  type-1 reading f(theta_end) - f(0), small angles): the width then covers how far the
  exact levelling change lies from the centre.

Decisions the paper leaves open:

* Eq 16. As printed, P <- P - gamma P q q' P with gamma = 1 / (lambda + q'Pq): no 1/lambda,
  so nothing is forgotten and lambda only weights the prior (it is RLS with lambda = 1 and
  P0 = p0 / lambda). ``eq16="exponential"`` is the standard RLS with exponential forgetting,
  P <- (P - gamma P q q' P) / lambda, which remembers about 1 / (1 - lambda) samples.
  docs/core.md gives the measurement that picked the default.
* Covariance wind-up (exponential form only). With lambda = 0.9, directions that a sample
  does not excite are divided by lambda at every step and P grows without bound. Whenever a
  diagonal entry would exceed ``p_max`` (default P0), its row and column are scaled down,
  P <- S P S with S diagonal, which keeps P symmetric positive definite (done together with
  the division by lambda, as one congruence). Forgetting also amplifies rounding: when P
  nearly singular loses definiteness, a non-positive diagonal entry flags it (cheaply) and P
  is replaced by its nearest matrix with eigenvalues in [p_max 1e-12, p_max] (counted).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from .network import IT2FNN, as_input_batch

Eq16 = Literal["printed", "exponential"]


@dataclass(frozen=True, eq=False)
class IlseResult:
    """A trained model and its training history."""

    model: IT2FNN
    rmse_history: np.ndarray  # RMSE = sqrt(E / N) over the whole data set (eqs 12-14)
    rmse_samples: np.ndarray  # samples processed when each RMSE was taken (0 = initial weights)
    weight_history_lower: np.ndarray  # (steps + 1, M, n_outputs): after each sample
    weight_history_upper: np.ndarray
    covariance_max_diag: np.ndarray  # (steps, n_outputs): the largest diagonal of each P
    rule_support: np.ndarray  # (M, n_outputs): samples' worth of firing each rule's width saw
    covariance_repairs: int  # steps at which P had lost definiteness to rounding and was mended


def regressors(model: IT2FNN, theta_deg: object, switch_from: IT2FNN | None = None) -> np.ndarray:
    """q_z for every sample and output, (N, n_outputs, 2M), with the switch points of
    ``switch_from``'s weights (default: the model's own)."""
    theta, _ = as_input_batch(theta_deg, len(model.inputs))
    firing = model.firing(theta)  # (2, M, N)
    high = (switch_from or model).kernel.switch_sets(firing)  # (N, E, M)
    return _q(firing[0].T, firing[1].T, high, model.n_outputs)


def _q(f_lower: np.ndarray, f_upper: np.ndarray, high: np.ndarray, n_outputs: int) -> np.ndarray:
    """Normalised firings [g~, h~] / 2, (N, n_outputs, 2M), from firings (N, M) and which rules
    fire high at each end (N, E, M)."""
    spread = (f_upper - f_lower)[:, None, :]
    firing = f_lower[:, None, :] + spread * high  # g for left ends, h for right ends
    firing = firing / firing.sum(axis=2, keepdims=True)
    return 0.5 * np.concatenate([firing[:, :n_outputs], firing[:, n_outputs:]], axis=2)


class _StepRegressor:
    """q for one sample with switch points from the current weights, as (2 n_out, M) rows
    [g~ / 2 of output 0, h~ / 2 of output 0, g~ / 2 of output 1, ...].

    The per-step form of the prediction kernel's candidates (type_reduction.py): the weights
    change at every ILSE step, so each end's order is sorted afresh and the candidates are
    prefix sums along it (one product with a triangular matrix, for numerator and
    denominator at once); the first minimum picks the switch point, as in the kernel. Every
    end is a left end of its signed weights, rows [lower of output 0, upper of output 0,
    lower of output 1, ...]. Constants and scratch are made once per training.
    """

    def __init__(self, n_rules: int, n_outputs: int) -> None:
        n_ends = 2 * n_outputs
        self.sign = np.concatenate([np.ones(n_rules), -np.ones(n_rules)])
        self.rows = np.arange(n_ends)[:, None]
        # column 0 holds the all-lower sums, columns 1.. the spreads in each end's order; one
        # product with [1; triu] gives every candidate's numerator and denominator
        self.prefix = np.vstack([np.ones(n_rules), np.triu(np.ones((n_rules, n_rules)))])
        self.sums = np.empty((2 * n_ends, n_rules + 1))  # numerators, then denominators

    def __call__(
        self,
        f_lower: np.ndarray,
        f_upper: np.ndarray,
        spread: np.ndarray,
        f_sum: float,
        w: np.ndarray,
    ) -> np.ndarray:
        n_ends = self.rows.shape[0]
        sums = self.sums
        ends = (w * self.sign).reshape(n_ends, -1)  # signed ends (E, M)
        order = ends.argsort(axis=1)
        spread_sorted = np.take(spread, order, out=sums[n_ends:, 1:])
        np.multiply(spread_sorted, ends[self.rows, order], out=sums[:n_ends, 1:])
        np.matmul(ends, f_lower, out=sums[:n_ends, 0])
        sums[n_ends:, 0] = f_sum
        candidates = sums @ self.prefix
        best = (candidates[:n_ends] / candidates[n_ends:]).argmin(axis=1)
        high = order.argsort(axis=1) <= best[:, None]  # rank <= switch point
        g = np.where(high, f_upper, f_lower)  # g for left ends, h for right ends (eqs 9-10)
        g *= 0.5 / g.sum(axis=1, keepdims=True)
        return g


def train_ilse(
    model: IT2FNN,
    theta_deg: object,
    u_mm: object,
    *,
    forgetting: float = 0.9,
    p0: float = 100.0,
    eq16: Eq16 = "printed",
    passes: int = 1,
    initial_weights: str = "zero",
    p_max: float | None = None,
    fixed_switch_points: bool = False,
    rmse_every: int | None = None,
    spread_sigmas: float = 1.0,
    theta_end_deg: object | None = None,
) -> IlseResult:
    """Train the consequent interval weights of ``model`` on (theta, u) pairs: centres by ILSE,
    half-widths from the rules' residual spread (module docstring).

    Args:
        model: antecedents (and, with ``initial_weights="model"``, starting weights).
        theta_deg: (N, n_inputs) inputs in degrees; u_mm: (N, n_outputs) targets in mm.
        forgetting: lambda in (0, 1]; the paper uses 0.9.
        p0: P^0 = p0 * I, the prior's variance (the paper: 100).
        eq16: "printed" (eq 16 as the paper prints it, no 1/lambda) or "exponential"
            (standard RLS forgetting, P divided by lambda at every step).
        passes: passes over the data in order.
        initial_weights: "zero" (w^0 = 0 as in the paper) or "model" (continue from its
            centres and half-widths; the spread statistics start afresh).
        p_max: bound on the covariance diagonal against wind-up, "exponential" only
            (default p0; inf disables).
        fixed_switch_points: hold the switch points at those of the initial weights (then the
            centres with lambda = 1 and spread_sigmas = 0 are exactly the regularised batch
            least-squares solution).
        rmse_every: also take the data-set RMSE every this many samples (default: per pass).
        spread_sigmas: half-width of a rule's interval in residual standard deviations.
        theta_end_deg: (N, n_inputs) the reading at which each adjustment was called level,
            if known: the spread then measures how far the exact levelling change, u plus
            the correction still missing there, lies from the centres (module docstring).

    Raises:
        ValueError: on shapes, non-finite data or parameters out of range.
    """
    theta, _ = as_input_batch(theta_deg, len(model.inputs))
    u = np.asarray(u_mm, dtype=float).reshape(-1, model.n_outputs)
    n_samples = theta.shape[0]
    if u.shape[0] != n_samples or n_samples == 0:
        raise ValueError(
            f"need as many u_mm rows as theta_deg rows (>0), got {u.shape[0]}, {n_samples}"
        )
    if not np.isfinite(u).all():
        raise ValueError("u_mm has non-finite values")
    if not 0.0 < forgetting <= 1.0:
        raise ValueError(f"forgetting must be in (0, 1], got {forgetting}")
    if eq16 not in ("printed", "exponential"):
        raise ValueError(f"eq16 must be 'printed' or 'exponential', got {eq16!r}")
    if not p0 > 0.0 or passes < 1:
        raise ValueError("need p0 > 0 and passes >= 1")
    if not spread_sigmas >= 0.0:
        raise ValueError(f"spread_sigmas must be >= 0, got {spread_sigmas}")
    if initial_weights not in ("zero", "model"):
        raise ValueError("initial_weights must be 'zero' or 'model'")
    p_max = p0 if p_max is None else p_max
    n_out, n_rules = model.n_outputs, model.n_rules
    missing = None  # (N, M): midpoint firing at the stop reading less that at level
    if theta_end_deg is not None:
        theta_end, _ = as_input_batch(theta_end_deg, len(model.inputs))
        if theta_end.shape[0] != n_samples:
            raise ValueError(f"need {n_samples} theta_end_deg rows, got {theta_end.shape[0]}")
        missing = _midpoint_firing(model, theta_end) - _midpoint_firing(
            model, np.zeros((1, len(model.inputs)))
        )

    if initial_weights == "zero":
        centre, spread_mm = np.zeros((n_out, n_rules)), np.zeros((n_out, n_rules))
    else:
        centre = 0.5 * (model.weights_lower + model.weights_upper).T
        spread_mm = 0.5 * (model.weights_upper - model.weights_lower).T
    start = _model_of(model, centre, spread_mm)
    f_lower, f_upper = model.firing_interval(theta)  # (N, M)
    spread = f_upper - f_lower
    f_sum = f_lower.sum(axis=1).tolist()
    step_regressor = _StepRegressor(n_rules, n_out)
    fixed_q = regressors(model, theta, switch_from=start) if fixed_switch_points else None
    cov = _Covariance(n_out, n_rules, p0, forgetting if eq16 == "exponential" else 1.0)
    spreads = _Spreads(spread_mm, spread_sigmas)
    steps = passes * n_samples
    # the weights as the step regressor takes them, (n_out, 2M): [lower, upper] per output
    w = np.concatenate([centre - spread_mm, centre + spread_mm], axis=1)
    w_lower, w_upper = w[:, :n_rules], w[:, n_rules:]
    half = spreads.half_width
    n_ends = 2 * n_out
    history = np.empty((steps + 1, n_out, 2 * n_rules))  # w after each sample
    history[0] = w
    max_diag = np.empty((steps, n_out))
    every = rmse_every or n_samples
    # w0 = 0 predicts exactly 0 everywhere: its RMSE needs no pass through the network
    rmse0 = (
        float(np.sqrt(np.sum(u**2) / n_samples))
        if initial_weights == "zero"
        else _rmse(start, theta, u)
    )
    rmse, rmse_at = [rmse0], [0]
    repairs = 0
    step = 0
    for _ in range(passes):
        for i in range(n_samples):
            if fixed_q is not None:
                q = fixed_q[i].reshape(n_ends, n_rules)
            else:
                q = step_regressor(f_lower[i], f_upper[i], spread[i], f_sum[i], w)
            # u = g~ . lower / 2 + h~ . upper / 2 = q_c . centre + q_s . half-width
            q_lower, q_upper = q[0::2], q[1::2]
            q_c = q_lower + q_upper
            target = u[i] - np.vecdot(q_upper - q_lower, half)
            max_diag[step], mended, posterior = cov.update(centre, q_c, target, forgetting, p_max)
            repairs += mended
            if missing is not None:  # the exact levelling change is u + f(theta_end)
                posterior = posterior + centre @ missing[i]
            half = spreads.update(q_c, posterior)
            np.subtract(centre, half, out=w_lower)
            np.add(centre, half, out=w_upper)
            step += 1
            history[step] = w
            if step % every == 0 and step % n_samples != 0:
                rmse.append(_rmse(_model_of(model, centre, half), theta, u))
                rmse_at.append(step)
        current = _model_of(model, centre, spreads.half_width)
        rmse.append(_rmse(current, theta, u))
        rmse_at.append(step)
    trained = current.with_weights(
        current.weights_lower,
        current.weights_upper,
        training={
            "method": "ilse-centres-residual-spreads",
            "forgetting": forgetting,
            "eq16": eq16,
            "p0": p0,
            "passes": passes,
            "spread_sigmas": spread_sigmas,
            "samples": n_samples,
            "rmse_mm": rmse[-1],
        },
    )
    return IlseResult(
        trained,
        np.array(rmse),
        np.array(rmse_at),
        history[:, :, :n_rules].transpose(0, 2, 1),
        history[:, :, n_rules:].transpose(0, 2, 1),
        max_diag,
        spreads.support.T.copy(),
        repairs,
    )


class _Spreads:
    """Half-widths of the rules' intervals: ``sigmas`` times the firing-weighted RMS of the
    a-posteriori residuals of the samples so far (one per rule and output).

    A sample's weight in rule k is the rule's normalised firing q_c (which sums to 1 over the
    rules), so ``support`` counts how many samples' worth of data a rule has seen. Every rule
    fires above zero at every input (RuleGrid's coverage check), so after the first sample
    every support is positive.
    """

    def __init__(self, start_mm: np.ndarray, sigmas: float) -> None:
        self.half_width = start_mm.copy()
        self.sigmas2 = sigmas * sigmas
        self.support = np.zeros_like(start_mm)
        self.squares = np.zeros_like(start_mm)  # sigmas^2 * sum of weight * residual^2

    def update(self, weight: np.ndarray, residual: np.ndarray) -> np.ndarray:
        self.support += weight
        squared = residual * residual if self.sigmas2 == 1.0 else self.sigmas2 * residual**2
        self.squares += weight * squared[:, None]
        np.sqrt(np.divide(self.squares, self.support, out=self.half_width), out=self.half_width)
        return self.half_width


def solve_batch_ls(
    model: IT2FNN,
    theta_deg: object,
    u_mm: object,
    *,
    p0: float | None = 100.0,
    switch_from: IT2FNN | None = None,
) -> IT2FNN:
    """Batch least squares for the interval centres, with ``model``'s half-widths held.

    Minimises sum ||u - Q_c c - Q_s s||^2 + ||c||^2 / p0 (the ILSE prior c^0 = 0, P^0 = p0 I;
    p0=None for plain least squares) with the switch points, and so Q, of ``switch_from``'s
    weights (default ``model``). Re-taking the switch points from the solution and solving
    again does not converge in general (the order of the weights keeps changing), so this is
    one solve: the reference that ILSE with lambda = 1 and fixed switch points equals.
    """
    theta, _ = as_input_batch(theta_deg, len(model.inputs))
    u = np.asarray(u_mm, dtype=float).reshape(-1, model.n_outputs)
    q = regressors(model, theta, switch_from=switch_from)  # (N, n_out, 2M)
    n_rules = model.n_rules
    q_lower, q_upper = q[:, :, :n_rules], q[:, :, n_rules:]
    half = 0.5 * (model.weights_upper - model.weights_lower).T  # (n_out, M)
    centre = np.empty((model.n_outputs, n_rules))
    for z in range(model.n_outputs):
        a = q_lower[:, z] + q_upper[:, z]
        target = u[:, z] - (q_upper[:, z] - q_lower[:, z]) @ half[z]
        normal = a.T @ a
        if p0 is not None:
            normal += np.eye(n_rules) / p0
        centre[z] = np.linalg.lstsq(normal, a.T @ target, rcond=None)[0]
    return _model_of(model, centre, half)


class _Covariance:
    """The RLS covariances of all outputs as P = diag(a) C diag(a), updated in place.

    The division by lambda and the wind-up bound are a diagonal congruence D P D at every
    step; in this form it only rescales the vector ``a`` (d numbers) instead of the matrix
    (d^2), which halves the cost of a step at this size. Numbers per output: P is (d, d).
    """

    def __init__(self, n_outputs: int, size: int, p0: float, forgetting: float) -> None:
        """``forgetting``: the lambda P is divided by at every step (1: none)."""
        self.forgetting = forgetting
        # without forgetting the factors a never change: keep them 1 and P in c itself
        self.plain = forgetting == 1.0
        scale = p0 if self.plain else 1.0
        self.c = np.repeat(np.eye(size)[None] * scale, n_outputs, axis=0)
        self.a = np.full((n_outputs, size), 1.0 if self.plain else np.sqrt(p0))
        self.steps = 0
        # a grows by at most lambda^-1/2 a step: look at it often enough that it cannot grow
        # by more than 1e100 between two looks (every 4,370 steps at lambda = 0.9)
        growth = -0.5 * np.log(forgetting)
        self.check_every = max(1, int(100 * np.log(10.0) / growth)) if growth > 0 else 1 << 62

    def update(
        self, w: np.ndarray, q: np.ndarray, u: np.ndarray, forgetting: float, p_max: float
    ) -> tuple[np.ndarray, bool, np.ndarray]:
        """One RLS step of every output (eqs 15-17, with forgetting and the bound when the
        covariance was made with forgetting < 1).

        ``w`` and ``q`` (n_out, d), ``u`` (n_out,); ``forgetting`` is the lambda of gamma
        (eq 17). Returns the largest diagonal of each new P, whether definiteness had to be
        mended, and the a-posteriori residuals u - q'w_new (n_out,).
        """
        c, a = self.c, self.a
        if self.plain:  # P = C: eq 16 as printed (or lambda = 1), the paper's path
            c_aq = pq = np.matmul(c, q[:, :, None])[:, :, 0]
        else:
            c_aq = np.matmul(c, (a * q)[:, :, None])[:, :, 0]
            pq = a * c_aq  # P q
        denominator = forgetting + np.vecdot(q, pq)  # 1 / gamma
        gain = (u - np.vecdot(q, w)) / denominator
        w += pq * gain[:, None]
        posterior = forgetting * gain  # u - q'w_new = (u - q'w) lambda / (lambda + q'Pq)
        # P - gamma P q q' P as v v' with v = C a q sqrt(gamma): exactly symmetric, since an
        # asymmetric rounding error is never excited and 1/lambda would grow it step by step
        v = c_aq / np.sqrt(denominator)[:, None]
        for z in range(c.shape[0]):  # a 2-D BLAS outer product is the fastest here
            c_z = c[z]
            c_z -= np.dot(v[z, :, None], v[z, None, :])
        if self.plain:  # no division: P only shrinks
            return np.diagonal(c, axis1=1, axis2=2).max(axis=1), False, posterior
        diag = a * a * np.diagonal(c, axis1=1, axis2=2)
        divide = self.forgetting
        if diag.min() <= 0.0:  # rounding lost definiteness, and 1/lambda would grow it
            for z in range(c.shape[0]):
                p = a[z, :, None] * c[z] * a[z, None, :] / divide
                c[z] = _nearest_definite(p, p_max)
            a[:] = 1.0
            return np.diagonal(c, axis1=1, axis2=2).max(axis=1), True, posterior
        # P / lambda and the wind-up bound S P S as one congruence D P D:
        # d_i^2 = min(1 / lambda, p_max / P_ii), so no diagonal ends above p_max
        d2 = np.minimum(1.0 / divide, p_max / diag)
        a *= np.sqrt(d2)
        self.steps += 1
        # keep the factors in range: fold them into c once they pass 1e100
        if self.steps % self.check_every == 0 and a.max() > 1e100:
            c *= a[:, :, None] * a[:, None, :]
            a[:] = 1.0
        return (d2 * diag).max(axis=1), False, posterior


def _nearest_definite(cov: np.ndarray, p_max: float) -> np.ndarray:
    """The covariance (d, d) with its eigenvalues clipped into [p_max * 1e-12, p_max]."""
    values, vectors = np.linalg.eigh(0.5 * (cov + cov.T))
    clipped: np.ndarray = (vectors * np.clip(values, p_max * 1e-12, p_max)) @ vectors.T
    return clipped


def _midpoint_firing(model: IT2FNN, theta: np.ndarray) -> np.ndarray:
    """Normalised midpoint firing (N, M): with it, centres c give the type-1 reading of the
    network, f(theta) ~ firing . c, used for the small corrections at stop readings."""
    f_lower, f_upper = model.firing_interval(theta)
    mid = f_lower + f_upper
    normalised: np.ndarray = mid / mid.sum(axis=1, keepdims=True)
    return normalised


def _model_of(model: IT2FNN, centre: np.ndarray, half_width: np.ndarray) -> IT2FNN:
    """The model with intervals centre -+ half_width, both (n_out, M)."""
    return model.with_weights((centre - half_width).T, (centre + half_width).T)


def _rmse(model: IT2FNN, theta: np.ndarray, u: np.ndarray) -> float:
    """sqrt((E_x + E_y) / N), eqs 12-14."""
    return float(np.sqrt(np.sum((u - model.predict(theta)) ** 2) / theta.shape[0]))
