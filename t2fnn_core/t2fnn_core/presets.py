"""The paper's network: five sets per input on [-6, 6] deg and the consequents of Tables 1-2."""

from __future__ import annotations

import numpy as np

from .fuzzy_sets import InputSets
from .network import IT2FNN, RuleGrid

LABELS = ("NB", "NS", "ZR", "PS", "PB")
CENTRES_DEG = (-6.0, -3.0, 0.0, 3.0, 6.0)
# The paper draws the sets (Fig 4) but prints no widths: this interval is our assumption.
SIGMA_DEG = (1.2, 1.8)
UNIVERSE_DEG = (-6.0, 6.0)

# Rows theta_y NB..PB, columns theta_x NB..PB; each entry [lower, upper] in mm.
TABLE_1_UX_MM = (
    (
        (34.6384, 104.0283),
        (17.6200, 41.8753),
        (19.0126, 21.3735),
        (19.9231, 43.5774),
        (41.7403, 99.4294),
    ),
    (
        (17.6320, 40.9025),
        (44.1999, 48.6525),
        (19.1361, 23.1038),
        (44.4670, 47.1031),
        (19.6939, 34.5232),
    ),
    (
        (-1.4157, -0.8939),
        (-1.5490, -0.3534),
        (-7.2618, 4.3008),
        (-1.0464, 0.8134),
        (-0.3499, 0.1310),
    ),
    (
        (-43.4602, -19.3997),
        (-47.1519, -40.5727),
        (-18.6420, -18.6374),
        (-48.6317, -43.9666),
        (-40.6944, -18.9890),
    ),
    (
        (-98.0743, -43.8629),
        (-37.6772, -19.2509),
        (-21.9452, -18.7983),
        (-41.9587, -18.7532),
        (-100.4452, -41.0768),
    ),
)
TABLE_2_UY_MM = (
    (
        (33.6385, 103.2333),
        (17.5543, 39.1302),
        (2.5712, 2.8789),
        (-39.6072, -20.0114),
        (-97.6042, -42.4389),
    ),
    (
        (17.6363, 39.4192),
        (40.7539, 47.2926),
        (1.7397, 3.0943),
        (-49.3998, -47.8134),
        (-42.5363, -21.1289),
    ),
    (
        (19.9065, 23.1437),
        (19.9813, 19.9894),
        (-5.1374, 6.1661),
        (-22.0722, -21.0073),
        (-23.1810, -20.6070),
    ),
    (
        (20.1400, 41.2859),
        (47.6908, 49.3785),
        (-2.5672, -1.4376),
        (-45.8555, -42.1699),
        (-40.1494, -18.7404),
    ),
    (
        (42.2360, 98.5407),
        (19.7849, 42.9565),
        (-2.8188, -2.4565),
        (-40.0838, -18.5723),
        (-100.3569, -38.8833),
    ),
)


def paper_rules(sigma_deg: tuple[float, float] = SIGMA_DEG) -> RuleGrid:
    """The paper's antecedents: NB..PB on theta_x and theta_y, product t-norm (25 rules)."""
    n = len(CENTRES_DEG)
    inputs = tuple(
        InputSets(
            name,
            LABELS,
            np.array(CENTRES_DEG),
            np.full(n, sigma_deg[0]),
            np.full(n, sigma_deg[1]),
            UNIVERSE_DEG,
        )
        for name in ("theta_x", "theta_y")
    )
    return RuleGrid(inputs, "product")


# A rule table: rows of (lower, upper) interval weights in mm.
RuleTable = tuple[tuple[tuple[float, float], ...], ...]


def table_to_weights(*tables: RuleTable) -> tuple[np.ndarray, np.ndarray]:
    """Rule tables (row = theta_y set j, column = theta_x set i) -> weights (M, outputs).

    Rule k = i * n_y + j (theta_x set i, theta_y set j), as in RuleGrid.
    """
    cells = np.array(tables, dtype=float)  # (outputs, j, i, 2)
    ordered = cells.transpose(2, 1, 0, 3)  # (i, j, outputs, 2)
    flat = ordered.reshape(-1, len(tables), 2)
    return flat[..., 0], flat[..., 1]


def paper_model() -> IT2FNN:
    """The T2FNN of the paper with the trained consequents printed in Tables 1 and 2."""
    lower, upper = table_to_weights(TABLE_1_UX_MM, TABLE_2_UY_MM)
    return IT2FNN(paper_rules(), lower, upper, ("u_x", "u_y"), {"source": "paper Tables 1-2"})
