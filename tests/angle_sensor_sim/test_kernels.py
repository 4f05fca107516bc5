"""The compiled signal chain against a plain-Python reference written here from the model's
description (angle_sensor_sim.model): one sensor pair at a time, one sample at a time."""

from __future__ import annotations

import math

import numpy as np
import pytest

from angle_sensor_sim.model import (
    InclinometerBatch,
    InclinometerParams,
    SensorErrors,
    sensor_axes,
)

BLOCK = InclinometerBatch._BLOCK
TOL_S = 1e-6


class Reference:
    """One sensor pair: low-pass over the actual interval, grid t0 + k / rate, bias, drift,
    noise, saturation, quantisation, dropout; draws in blocks of BLOCK per seed."""

    def __init__(self, p: InclinometerParams, seed: int, e: SensorErrors) -> None:
        self.p, self.e, self.seed = p, e, seed
        self.axes = sensor_axes(p, e)
        self.restart()

    def restart(self) -> None:
        self.rng = np.random.default_rng(self.seed)
        self.drift_rng = np.random.default_rng([self.seed, 1])
        self.used = BLOCK
        self.filtered: list[float] | None = None
        self.drift = [0.0, 0.0]
        self.rejected = self.dropouts = 0

    def update(self, t: float, f: np.ndarray) -> list[float] | None:
        if not (math.isfinite(t) and all(math.isfinite(v) for v in f)):
            self.rejected += 1
            return None
        if self.filtered is not None and t < self.last_t:  # time went back: start over
            self.restart()
        raw = []
        for axis in self.axes:
            s = (axis[0] * f[0] + axis[1] * f[1] + axis[2] * f[2]) * (1.0 / self.p.gravity_m_s2)
            raw.append(math.degrees(math.asin(min(max(s, -1.0), 1.0))))
        if self.filtered is None:
            self.filtered, self.t0, self.k, self.last_sample = raw, t, 0, t
        else:
            tau = 1.0 / (2.0 * math.pi * self.p.lowpass_hz)
            gain = 1.0 - math.exp(-(t - self.last_t) / tau)
            self.filtered = [y + gain * (r - y) for y, r in zip(self.filtered, raw, strict=True)]
        self.last_t = t
        period = 1.0 / self.p.rate_hz
        if t < self.t0 + self.k * period - TOL_S:
            return None
        self.k = int((t - self.t0 + TOL_S) / period) + 1
        if self.used == BLOCK:
            self.noise = self.rng.normal(0.0, 1.0, (BLOCK, 2))
            self.uniform = self.rng.random(BLOCK)
            if self.e.drift_deg_per_sqrt_s > 0.0:
                self.walk = self.drift_rng.normal(0.0, 1.0, (BLOCK, 2))
            self.used = 0
        d, self.used = self.used, self.used + 1
        if self.e.drift_deg_per_sqrt_s > 0.0:
            step = self.e.drift_deg_per_sqrt_s * math.sqrt(max(t - self.last_sample, 0.0))
            self.drift = [x + step * w for x, w in zip(self.drift, self.walk[d], strict=True)]
        self.last_sample = t
        r, q = self.p.range_deg, self.p.resolution_deg
        out = []
        for k in range(2):
            v = self.filtered[k] + self.p.bias_deg[k] + self.drift[k]
            v = min(max(v + self.noise[d, k] * self.p.noise_std_deg, -r), r)
            if q > 0.0:
                v = min(max(round(v / q) * q, -r), r)  # round(): half to even, as rint
            out.append(v)
        if self.uniform[d] < self.p.dropout_probability:
            self.dropouts += 1
            return None
        return out


@pytest.mark.parametrize("seed", [0, 1])
def test_the_compiled_chain_equals_the_reference(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = 12
    params = [
        InclinometerParams(
            rate_hz=float(rng.choice([20.0, 50.0, 13.3, 200.0])),
            noise_std_deg=float(rng.uniform(0.0, 0.2)),
            resolution_deg=float(rng.choice([0.0, 0.01, 0.003])),
            lowpass_hz=float(rng.uniform(1.0, 20.0)),
            dropout_probability=float(rng.choice([0.0, 0.3])),
            bias_deg=(float(rng.uniform(-1, 1)), float(rng.uniform(-1, 1))),
            range_deg=float(rng.choice([30.0, 3.0])),  # 3 deg: saturation happens
        )
        for _ in range(n)
    ]
    errors = [
        SensorErrors(float(rng.choice([0.0, 0.02])), tuple(rng.uniform(-2, 2, 3)))  # type: ignore[arg-type]
        for _ in range(n)
    ]
    batch = InclinometerBatch(params, list(range(n)), errors)
    refs = [Reference(p, i, e) for i, (p, e) in enumerate(zip(params, errors, strict=True))]
    t, samples = 0.0, 0
    for k in range(4000):  # over several blocks of draws; steps of 3-9 ms
        f = np.column_stack([rng.normal(0, 2, n), rng.normal(0, 2, n), rng.normal(9.8, 0.3, n)])
        f[rng.random(n) < 0.02] = np.nan  # a row's input lost
        if k % 700 == 3:
            f[:, 2] = 100.0  # beyond g: the sine clips
        stamp = math.nan if k % 911 == 5 else t
        if k == 2500:
            stamp = t = t - 1.5  # every row's time goes back: each restarts
        out = batch.update(stamp, f)
        for i, ref in enumerate(refs):
            want = ref.update(stamp, f[i])
            if want is None:
                assert np.isnan(out[i]).all(), (k, i)
            else:
                np.testing.assert_allclose(out[i], want, rtol=0, atol=1e-12)
                samples += 1
        t += 0.003 * (1 + k % 3)
    assert samples > 5000
    assert batch.dropouts.tolist() == [r.dropouts for r in refs]
    assert batch.rejected_inputs.tolist() == [r.rejected for r in refs]


def test_forces_of_the_wrong_shape_are_refused_before_any_kernel_reads_them() -> None:
    batch = InclinometerBatch([InclinometerParams()] * 2, [0, 1])
    for bad in (np.zeros((1, 3)), np.zeros((2, 2)), np.zeros((3, 3)), np.zeros(6)):
        with pytest.raises(ValueError, match=r"shape \(2, 3\)"):
            batch.update(0.0, bad)
        with pytest.raises(ValueError, match=r"shape \(2, 3\)"):
            batch.raw_angles_deg(bad)
    level = np.array([[0.0, 0.0, 9.81]] * 2)
    assert np.isfinite(batch.update(0.0, level)).all()  # the state was left as it was
