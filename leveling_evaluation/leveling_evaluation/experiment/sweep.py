"""A sweep over payloads the controllers were not tuned for, against a classical baseline.

Payloads are drawn uniformly: mass 20-80 kg, CoG depth 0.1-0.5 m, rest tilt in
[-5.8, 5.8]^2 deg (redrawn while the levelling position would leave the stroke), sensor noise
0-0.05 deg. Every controller sees the same payloads and seeds. Starts stop at the paper's
5.8 deg: a rest tilt within a sensor-noise-and-gust margin of the +-6 deg safety limit
trips the policy's FAULT by design, which would measure the safety limit, not the control.
"""

from __future__ import annotations

import numpy as np

from .runs import CONTROLLERS, RunResult, RunSpec

SUCCESS_S = 20.0
MAX_START_DEG = 5.8
MAX_LEVELLING_MM = 120.0  # keep the levelling position inside the +-150 mm stroke
GAIN_MM_PER_DEG_BOUND = 14.0  # upper end of the rig's gain over CoG depths up to 0.5 m


def sweep_specs(n: int, seed: int, model_path: str = "", engine: str = "native") -> list[RunSpec]:
    rng = np.random.default_rng(seed)
    specs = []
    for i in range(n):
        while True:
            tilt = rng.uniform(-MAX_START_DEG, MAX_START_DEG, 2)
            if np.max(np.abs(tilt)) * GAIN_MM_PER_DEG_BOUND <= MAX_LEVELLING_MM:
                break
        mass = float(rng.uniform(20.0, 80.0))
        depth = float(rng.uniform(0.1, 0.5))
        noise = float(rng.uniform(0.0, 0.05))
        run_seed = seed * 100_000 + i
        for controller in CONTROLLERS:
            specs.append(
                RunSpec(
                    controller,
                    (float(tilt[0]), float(tilt[1])),
                    run_seed,
                    mass,
                    depth,
                    noise,
                    model_path=model_path,
                    engine=engine,
                    tags={"payload": i},
                )
            )
    return specs


def summarise(results: list[RunResult]) -> dict[str, dict[str, object]]:
    summary: dict[str, dict[str, object]] = {}
    for controller in CONTROLLERS:
        mine = [r for r in results if r.spec.controller == controller]
        settle = np.array([np.inf if r.settle_s is None else r.settle_s for r in mine])
        ok = settle <= SUCCESS_S
        floors = np.array([r.travel_floor_s for r in mine])
        summary[controller] = {
            "runs": len(mine),
            "success_rate": float(ok.mean()) if mine else None,
            "median_settle_s": float(np.median(settle[ok])) if ok.any() else None,
            "p90_settle_s": float(np.percentile(settle[ok], 90)) if ok.any() else None,
            "max_settle_s": float(settle[ok].max()) if ok.any() else None,
            "median_excess_over_floor_s": float(np.median(settle[ok] - floors[ok]))
            if ok.any()
            else None,
            "failures": [
                r.spec.tags.get("payload") for r, good in zip(mine, ok, strict=True) if not good
            ],
        }
    return summary
