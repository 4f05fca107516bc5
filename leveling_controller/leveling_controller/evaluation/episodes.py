"""Many closed-loop episodes as one call: the interface between studies and simulators.

An `EpisodeSpec` says everything that makes one episode differ from another (controller,
payload, start, sensor errors, gusts, seed); `simulate` runs a list of them and returns one
`BatchResult` of arrays, episode by episode in the order given. Studies and experiments
build specs and read results; how the episodes are stepped (one at a time here, or all at
once in a batched simulator) is the simulator's business, and a result never depends on how
a list is split into calls.

    result = simulate([EpisodeSpec("t2fnn", (5.8, 2.7), seed=1)])
    result.settle_s[0], result.true_deg[0]        # s, (K, 2) deg every sample_period_s
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from functools import cache

import numpy as np

from angle_sensor_sim.model import InclinometerParams
from cable_rig_sim.physics import RigParams
from leveling_controller.evaluation.lockstep import EpisodeConfig, run_episode
from leveling_controller.policy import InverseModel, load_inverse_model

__all__ = ["NETWORKS", "BatchResult", "EpisodeSpec", "simulate"]

NETWORKS = ("t2fnn", "t1fnn")
SETTLE_TOL_DEG = 0.2  # the paper's levelling requirement


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode from rest. Angles in deg, lengths in m, forces in N.

    ``rig`` and ``sensor`` name further `RigParams` / `InclinometerParams` fields as
    (name, value) pairs, for uncertainties a study sweeps beyond the common ones below.
    """

    network: str
    initial_deg: tuple[float, float]
    seed: int = 0
    model_path: str = ""  # "" is the shipped default model
    payload_mass_kg: float = 50.0
    cog_depth_m: float = 0.2
    noise_std_deg: float = 0.03
    bias_deg: tuple[float, float] = (0.0, 0.0)
    wind_force_std_n: float = 0.0
    duration_s: float = 20.0
    rig: tuple[tuple[str, object], ...] = field(default=())
    sensor: tuple[tuple[str, object], ...] = field(default=())

    def __post_init__(self) -> None:
        if self.network not in NETWORKS:
            raise ValueError(f"network must be one of {NETWORKS}, got {self.network!r}")

    def episode_config(self) -> EpisodeConfig:
        """The lockstep configuration of this episode."""
        rig = RigParams(
            payload_mass_kg=self.payload_mass_kg,
            cog_offset_m=(0.0, 0.0, -self.cog_depth_m),
            initial_tilt_deg=self.initial_deg,
            wind_force_std_n=self.wind_force_std_n,
        )
        sensor = InclinometerParams(noise_std_deg=self.noise_std_deg, bias_deg=self.bias_deg)
        return EpisodeConfig(
            rig=replace(rig, **dict(self.rig)),
            sensor=replace(sensor, **dict(self.sensor)),
            duration_s=self.duration_s,
            seed=self.seed,
        )


@cache
def network(model_path: str, name: str) -> InverseModel:
    """The inverse model of a spec, loaded once per process."""
    return load_inverse_model(model_path or None, name)


@dataclass(frozen=True)
class BatchResult:
    """Outcomes of N episodes, row i for spec i.

    Attributes:
        t_s: (K,) sample times, every ``sample_period_s`` from the first.
        true_deg: (N, K, 2) true [theta_x, theta_y] at those times.
        settle_s: (N,) earliest time from which |true tilt| < 0.2 deg on both axes to the
            end of the episode; inf if never.
        final_true_deg: (N, 2) true tilt at the end.
    """

    t_s: np.ndarray
    true_deg: np.ndarray
    settle_s: np.ndarray
    final_true_deg: np.ndarray


def simulate(specs: Sequence[EpisodeSpec], sample_period_s: float = 0.1) -> BatchResult:
    """Run every spec; all must share duration_s. Reference path: one lockstep episode each."""
    if not specs:
        raise ValueError("simulate needs at least one episode")
    if len({s.duration_s for s in specs}) != 1:
        raise ValueError("all episodes of one call must have the same duration_s")
    rows = []
    for spec in specs:
        cfg = spec.episode_config()
        result = run_episode(network(spec.model_path, spec.network), cfg)
        every = max(1, round(sample_period_s / cfg.physics_dt_s))
        rows.append((result.t_s[every - 1 :: every], result.true_deg[every - 1 :: every]))
        rows[-1] += (result.settling_time_s(SETTLE_TOL_DEG), result.final_true_deg)
    return BatchResult(
        t_s=rows[0][0].copy(),
        true_deg=np.stack([r[1] for r in rows]),
        settle_s=np.array([r[2] for r in rows], dtype=float),
        final_true_deg=np.stack([r[3] for r in rows]),
    )
