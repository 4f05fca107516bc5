"""Closed loop without ROS: the paper's four starts, untuned payloads, faults mid-run."""

from __future__ import annotations

import math

import numpy as np
import pytest

from angle_sensor_sim.model import InclinometerParams
from cable_rig_sim.physics import RigParams
from leveling_controller.policy import DEFAULT_MODEL_PATH, State, load_inverse_model
from leveling_evaluation.lockstep import EpisodeConfig, run_episode, settling_time_s
from t2fnn_core import paper_model

pytestmark = pytest.mark.slow  # closed-loop episodes of tens of simulated seconds

PAPER_STARTS_DEG = [(5.8, 2.7), (-5.6, -2.6), (5.0, 5.0), (-5.0, -5.0)]
MODELS = {"paper t2fnn": paper_model(), "paper t1fnn": paper_model().to_t1()}
if DEFAULT_MODEL_PATH.exists():  # the shipped trained model, the node's default
    MODELS |= {
        f"shipped {n}": load_inverse_model(DEFAULT_MODEL_PATH, n) for n in ("t2fnn", "t1fnn")
    }


def test_settling_time_is_the_start_of_the_final_stay_in_the_band():
    t = np.arange(1, 7) * 1.0
    theta = np.array([[1, 0], [0.1, 0], [0.3, 0], [0, -0.1], [0, 0], [0.1, 0.1]])
    assert settling_time_s(t, theta, 0.2) == 4.0
    assert settling_time_s(t, np.zeros((6, 2)), 0.2) == 0.0
    theta[-1] = [0, -0.25]
    assert settling_time_s(t, theta, 0.2) == math.inf


@pytest.mark.parametrize("network", MODELS)
def test_paper_starts_level_within_20_s_true_and_measured(network):
    times = []
    for start in PAPER_STARTS_DEG:
        cfg = EpisodeConfig(rig=RigParams(initial_tilt_deg=start), duration_s=25.0)
        r = run_episode(MODELS[network], cfg)
        settle = r.settling_time_s()
        assert settle <= 20.0, (start, settle)
        assert r.settling_time_s(measured=True) <= 20.0, start
        assert settle >= r.travel_floor_s  # sanity: nothing beats the speed limit
        assert r.state[-1] == State.LEVEL
        assert np.all(np.abs(r.command_m) <= 0.15)
        times.append(settle)
    assert float(np.median(times)) <= 12.0


@pytest.mark.parametrize(
    ("mass_kg", "depth_m", "noise_deg", "start"),
    [(20.0, 0.5, 0.05, (5.8, 2.7)), (80.0, 0.1, 0.05, (-5.0, -5.0)), (35.0, 0.4, 0.0, (3.0, -4.0))],
)
def test_untuned_payloads_level_within_20_s(mass_kg, depth_m, noise_deg, start):
    cfg = EpisodeConfig(
        rig=RigParams(
            payload_mass_kg=mass_kg, cog_offset_m=(0, 0, -depth_m), initial_tilt_deg=start
        ),
        sensor=InclinometerParams(noise_std_deg=noise_deg),
        duration_s=25.0,
        seed=3,
    )
    r = run_episode(paper_model(), cfg)
    assert r.settling_time_s() <= 20.0
    assert np.max(np.abs(r.final_true_deg)) < 0.2


def test_a_sensor_that_stops_holds_the_units_and_the_loop_recovers():
    def blackout(t_s, reading):
        return None if 2.0 <= t_s < 4.0 else reading

    cfg = EpisodeConfig(rig=RigParams(initial_tilt_deg=(5.8, 2.7)), duration_s=25.0)
    r = run_episode(paper_model(), cfg, sample_hook=blackout)
    hold = (r.t_s > 2.6) & (r.t_s < 4.0)
    assert set(r.state[hold]) == {"HOLD"}
    # Stopped where they were: the units travel at most the braking distance in the gap.
    assert np.ptp(r.unit_pos_m[hold], axis=0).max() < 1e-3
    assert r.settling_time_s() <= 20.0 and r.state[-1] == "LEVEL"


def test_nan_samples_are_ignored_and_an_out_of_range_burst_trips_fault_for_good():
    def inject(t_s, reading):
        if reading is None:
            return None
        if 1.0 <= t_s < 2.0:
            return np.array([math.nan, reading[1]])
        if 3.0 <= t_s < 4.0:
            return np.array([7.0, reading[1]])
        return reading

    cfg = EpisodeConfig(rig=RigParams(initial_tilt_deg=(5.8, 2.7)), duration_s=8.0)
    r = run_episode(paper_model(), cfg, sample_hook=inject)
    assert "FAULT" not in set(r.state[r.t_s < 3.0])
    assert set(r.state[(r.t_s > 1.6) & (r.t_s < 2.0)]) == {"HOLD"}  # rejected: data stale
    assert set(r.state[r.t_s > 3.5]) == {"FAULT"}
    stopped = r.t_s > 4.0
    assert np.ptp(r.unit_pos_m[stopped], axis=0).max() < 1e-6
    assert np.max(np.abs(r.true_deg[-1])) > 1.0  # latched: no more levelling
