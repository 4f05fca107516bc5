"""The controller refuses implausible models, and keeps its claim on the rig's commands."""

from __future__ import annotations

import os
import random
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from leveling_common.interface import ISOLATED_DOMAIN_IDS
from leveling_controller.policy import Keepalive, check_model_gains, load_inverse_model
from t2fnn_core import IT2FNN, paper_model

VENV_BIN = Path(sys.executable).parent


@pytest.mark.parametrize(
    "model",
    [
        load_inverse_model("", "t2fnn"),
        load_inverse_model("", "t1fnn"),
        paper_model(),
        paper_model().to_t1(),
    ],
    ids=["shipped t2fnn", "shipped t1fnn", "paper", "paper t1"],
)
def test_shipped_and_paper_models_pass_with_their_gains(model: object) -> None:
    gain = check_model_gains(model, 100.0)  # type: ignore[arg-type]
    assert 10.0 < gain < 20.0


def scaled(model: IT2FNN, factor: float) -> IT2FNN:
    return model.with_weights(model.weights_lower * factor, model.weights_upper * factor)


def test_a_model_with_weights_a_million_times_too_large_is_refused() -> None:
    with pytest.raises(ValueError, match=r"implausible model: .* more than max_model_gain"):
        check_model_gains(scaled(paper_model(), 1e6), 100.0)
    # The bound is the parameter: 10x is refused at 100 mm/deg, passes at 1000.
    assert check_model_gains(scaled(paper_model(), 10.0), 1000.0) > 100.0
    with pytest.raises(ValueError):
        check_model_gains(scaled(paper_model(), 10.0), 100.0)
    with pytest.raises(ValueError), np.errstate(over="ignore"):  # near the float limit
        check_model_gains(scaled(paper_model(), 2e306), 100.0)


def test_keepalive_resends_the_last_target_after_its_period_only() -> None:
    k = Keepalive(0.5)
    assert k.command(0.0, None) is None  # nothing to repeat yet
    target = np.array([0.01, -0.02])
    assert k.command(0.1, target) is target
    assert k.command(0.3, None) is None
    assert k.command(0.6, None) is target  # 0.5 s after the last command
    assert k.command(0.9, None) is None
    other = np.array([0.0, 0.0])
    assert k.command(1.0, other) is other and k.command(1.4, None) is None


@pytest.mark.slow  # a process
def test_the_node_refuses_an_implausible_model_at_start_up_with_one_line(tmp_path: Path) -> None:
    path = tmp_path / "huge.json"
    scaled(paper_model(), 1e6).save(path)
    env = {
        **os.environ,
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        "ROS_DOMAIN_ID": str(random.choice(ISOLATED_DOMAIN_IDS)),
    }
    run = subprocess.run(
        [str(VENV_BIN / "leveling-controller"), "--ros-args", "-p", f"model_path:={path}"],
        capture_output=True,
        text=True,
        timeout=60,
        env=env,
    )
    assert run.returncode == 2
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in run.stderr
    assert lines[0].startswith(f"leveling_controller: {path}: implausible model")
