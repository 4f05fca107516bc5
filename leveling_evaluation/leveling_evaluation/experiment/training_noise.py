"""Noisy training data: a model trained from a sloppier operator's simulated session.

The paper's third source of uncertainty is the training data itself, taken from manual
adjustment. Here the operator of the simulated session (leveling_evaluation.manual_session)
leaves each payload "level" within a tolerance drawn from a range; a wider range gives
noisier (theta, u) pairs. The pairs are the operator's own read angle and the units' change,
with the reading at which the operator called it level (what t2fnn-train extracts from the
bag, taken here from the generator to skip the recording), and an IT2FNN is trained as
t2fnn-train does (centres by ILSE, widths from the data's spread). The study's
training-data factor (`operator_tolerance_deg`) runs these models and their T1 counterparts.
"""

from __future__ import annotations

import numpy as np

from leveling_evaluation.manual_session import (
    OperatorParams,
    SessionConfig,
    simulate_session,
)
from leveling_training.train import interval_stats
from t2fnn_core import paper_model, train_ilse


def train_operator_model(
    tolerance_deg: tuple[float, float],
    seed: int,
    path: str,
    adjustments: int,
    stretch_adjustments: int = 0,
) -> dict[str, object]:
    """Simulate one session (in stretches of ``stretch_adjustments``, 0: one), train by
    ILSE, save the model to path; what the pairs were."""
    session = simulate_session(
        SessionConfig(adjustments=adjustments, stretch_adjustments=stretch_adjustments),
        OperatorParams(tolerance_deg=tolerance_deg),
        seed,
        lambda *_: None,
    )
    used = [a for a in session if not a.gave_up]
    theta = np.array([a.theta_read_deg for a in used])
    u = np.array([a.u_change_mm for a in used])
    exact = np.array([a.u_level_change_mm for a in used])
    # the reading at which the operator called it level, as t2fnn-train takes from the bag
    theta_end = np.array([a.final_read_deg for a in used])
    result = train_ilse(paper_model(), theta, u, theta_end_deg=theta_end)
    result.model.save(path)
    widths = interval_stats(result, theta, u)
    return {
        "tolerance_deg": list(tolerance_deg),
        "session_seed": seed,
        "adjustments": adjustments,
        "stretch_adjustments": stretch_adjustments,
        "pairs": len(used),
        "pair_noise_rms_mm": float(np.sqrt(np.mean(np.sum((u - exact) ** 2, axis=1)))),
        "train_rmse_mm": float(result.rmse_history[-1]),
        # what the interval weights learned from the data (docs/core.md, "Interval widths")
        **{k: widths[k] for k in ("median_width_mm", "max_width_mm", "median_output_width_mm")},
        "model_path": path,
    }
