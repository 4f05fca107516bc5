"""t2fnn_core speed: predict latency and throughput, ILSE pass time, against a baseline.

The baseline is the straightforward per-input numpy implementation: memberships, firing
intervals, then Karnik-Mendel for each interval end (the paper's Appendix), one input at a
time; and ILSE with KM switch points and np.outer updates. Both run in the same process.
Run with one BLAS thread (the Makefile sets OPENBLAS_NUM_THREADS=1): "one core".
"""

from __future__ import annotations

import time

import numpy as np

from t2fnn_core import IT2FNN, paper_model, train_ilse
from t2fnn_core.type_reduction import karnik_mendel


def baseline_predict(model: IT2FNN, theta: np.ndarray) -> np.ndarray:
    """Per-input reference: eqs 3-7 by hand, KM per end, eq 11."""
    x_sets, y_sets = model.inputs
    lo_x = np.exp(-0.5 * ((theta[0] - x_sets.centres_deg) / x_sets.sigma_lower_deg) ** 2)
    hi_x = np.exp(-0.5 * ((theta[0] - x_sets.centres_deg) / x_sets.sigma_upper_deg) ** 2)
    lo_y = np.exp(-0.5 * ((theta[1] - y_sets.centres_deg) / y_sets.sigma_lower_deg) ** 2)
    hi_y = np.exp(-0.5 * ((theta[1] - y_sets.centres_deg) / y_sets.sigma_upper_deg) ** 2)
    f_lo = np.outer(lo_x, lo_y).ravel()
    f_hi = np.outer(hi_x, hi_y).ravel()
    u = np.empty(model.n_outputs)
    for z in range(model.n_outputs):
        left, _ = karnik_mendel(f_lo, f_hi, model.weights_lower[:, z], right=False)
        right, _ = karnik_mendel(f_lo, f_hi, model.weights_upper[:, z], right=True)
        u[z] = 0.5 * (left + right)
    return u


def baseline_ilse(model: IT2FNN, theta: np.ndarray, u: np.ndarray, lam: float = 0.9) -> np.ndarray:
    """The training method per sample in plain numpy: KM switch points of the current
    intervals, np.outer RLS updates of the centres (eq 16 as printed), residual spreads."""
    n_rules = model.n_rules
    centre = np.zeros((model.n_outputs, n_rules))
    half = np.zeros_like(centre)
    support, squares = np.zeros_like(centre), np.zeros_like(centre)
    cov = [np.eye(n_rules) * 100.0 for _ in range(model.n_outputs)]
    f_lo_all, f_hi_all = model.firing_interval(theta)
    for i in range(theta.shape[0]):
        f_lo, f_hi = f_lo_all[i], f_hi_all[i]
        for z in range(model.n_outputs):
            g = []
            for weights, right in ((centre[z] - half[z], False), (centre[z] + half[z], True)):
                _, switch = karnik_mendel(f_lo, f_hi, weights, right=right)
                order = np.argsort(weights, kind="stable")
                high = np.zeros(n_rules, bool)
                high[order[switch:] if right else order[:switch]] = True
                f = np.where(high, f_hi, f_lo)
                g.append(f / f.sum())
            q_c, q_s = 0.5 * (g[0] + g[1]), 0.5 * (g[1] - g[0])
            target = u[i, z] - q_s @ half[z]
            pq = cov[z] @ q_c
            gain = 1.0 / (lam + q_c @ pq)
            centre[z] += gain * pq * (target - q_c @ centre[z])
            cov[z] = cov[z] - gain * np.outer(pq, pq)
            support[z] += q_c
            squares[z] += q_c * (target - q_c @ centre[z]) ** 2
        half = np.sqrt(squares / support)
    return np.concatenate([centre - half, centre + half], axis=1)


def median_us(fn, repeats: int) -> float:
    times = np.empty(repeats)
    for r in range(repeats):
        start = time.perf_counter()
        fn()
        times[r] = time.perf_counter() - start
    return float(np.median(times) * 1e6)


def main() -> None:
    model = paper_model()
    rng = np.random.default_rng(0)
    one = np.array([1.3, -2.1])
    # best of several blocks: one block's median can sit in a burst of other load
    single = min(median_us(lambda: model.predict(one), 1000) for _ in range(7))
    single_base = min(median_us(lambda: baseline_predict(model, one), 300) for _ in range(7))
    print(
        f"predict, one input:   {single:8.1f} us median   baseline {single_base:8.1f} us"
        f"   speed-up {single_base / single:5.1f}x   (target <= 15 us)"
    )

    batch = rng.uniform(-6, 6, (200_000, 2))
    model.predict(batch[:5000])
    best = min(median_us(lambda: model.predict(batch), 1) for _ in range(5))
    rate = batch.shape[0] / (best * 1e-6)
    few = batch[:2000]
    base_s = median_us(lambda: [baseline_predict(model, t) for t in few], 1) * 1e-6
    base_rate = few.shape[0] / base_s
    print(
        f"predict, batch:       {rate / 1e6:8.2f} M inputs/s     baseline {base_rate / 1e3:8.1f} k/s"
        f"   speed-up {rate / base_rate:5.0f}x   (target >= 2 M/s)"
    )
    for name, net in (("T1FNN predict, batch:", model.to_t1()),):
        t1 = min(median_us(lambda n=net: n.predict(batch), 1) for _ in range(3))
        print(f"{name} {batch.shape[0] / (t1 * 1e-6) / 1e6:8.2f} M inputs/s")

    theta = rng.uniform(-6, 6, (492, 2))
    u = -10.0 * theta[:, ::-1] + rng.normal(0, 1.0, (492, 2))
    train_ilse(model, theta[:50], u[:50])
    ilse = min(median_us(lambda: train_ilse(model, theta, u), 1) for _ in range(5)) / 1e3
    base = median_us(lambda: baseline_ilse(model, theta, u), 1) / 1e3
    print(
        f"ILSE, 492 pairs:      {ilse:8.1f} ms per pass   baseline {base:8.1f} ms"
        f"   speed-up {base / ilse:5.1f}x   (target <= 20 ms)"
    )


if __name__ == "__main__":
    main()
