"""Where the rig's parts are now, for pictures and the 3-D scene (pure, no ROS).

Each engine's ``scene()`` returns a `RigScene` from its own state, so a picture shows what
that engine computes, not a redrawing of it. World frame: the trolley at the origin, z up
(the MuJoCo model's world); the body frame is the one of docs/rig.md (origin at the centre
of the top surface, which is also the inclinometer mount).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike


@dataclass(frozen=True)
class RigScene:
    """The rig's geometry now, world frame, metres (arrays are read-only copies).

    Attributes:
        origin_m: (3,) the body frame's origin: top-surface centre, the inclinometer mount.
        orientation_xyzw: (4,) body -> world rotation as a unit quaternion.
        rotation: (3, 3) the same rotation as a matrix.
        hook_m: (3,) the hook, where the four legs and the hoist rope meet.
        trolley_m: (3,) the hoist rope's fixed upper end.
        corners_m: (4, 3) the leg anchors A, B, C, D.
        leg_tensions_n: (4,) tension of legs A, B, C, D, N (0: slack).
        sliders_m: (2, 3) the sliders of unit x (on diagonal D1) and unit y (on D2).
        cog_m: (3,) the centre of gravity of everything the bridle carries.
        weights_m: (K, 3) the added weights.
        half_size_m: (2,) half the worktable's length and width (body x, y).
        payload_cog_body_m: (3,) the payload's own CoG in the body frame (where to draw it).
        true_tilt_rad: (2,) [theta_x, theta_y], as rig/true_inclination.
        load_weight_n: the weight the bridle carries (scale for the legs' tensions).
    """

    origin_m: np.ndarray
    orientation_xyzw: np.ndarray
    rotation: np.ndarray
    hook_m: np.ndarray
    trolley_m: np.ndarray
    corners_m: np.ndarray
    leg_tensions_n: np.ndarray
    sliders_m: np.ndarray
    cog_m: np.ndarray
    weights_m: np.ndarray
    half_size_m: np.ndarray
    payload_cog_body_m: np.ndarray
    true_tilt_rad: np.ndarray
    load_weight_n: float

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if isinstance(value, np.ndarray):
                frozen = np.array(value, dtype=float)
                frozen.setflags(write=False)
                object.__setattr__(self, name, frozen)

    @property
    def slack(self) -> np.ndarray:
        """(4,) bool: which legs carry nothing."""
        slack: np.ndarray = self.leg_tensions_n <= 0.0
        return slack

    def to_world(self, body_m: ArrayLike) -> np.ndarray:
        """Body-frame points (..., 3) in the world frame."""
        world: np.ndarray = self.origin_m + np.asarray(body_m, float) @ self.rotation.T
        return world

    @property
    def normal(self) -> np.ndarray:
        """(3,) the table's normal (body z) in the world frame."""
        normal: np.ndarray = self.rotation[:, 2].copy()
        return normal
