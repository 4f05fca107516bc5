"""The rig's two engines behind one interface: `make_rig(engine, params, seed, backlash)`,
and N rigs of one engine as a batch for closed-loop episodes: `make_batch`.

Both give the same commands, outputs and payload changes (docs/rig.md "Two engines"); the
MuJoCo one is imported only when asked for, so the native path needs no mujoco wheel.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, TypeAlias

import numpy as np

from cable_rig_sim.params import RigParams

if TYPE_CHECKING:
    from cable_rig_sim.batch import RigBatch
    from cable_rig_sim.mujoco_rig import MujocoBatch, MujocoRig
    from cable_rig_sim.physics import CableRig

    # Either engine's rig; import it under TYPE_CHECKING (importing mujoco takes a while).
    Rig: TypeAlias = CableRig | MujocoRig
    Batch: TypeAlias = RigBatch | MujocoBatch

ENGINES = ("native", "mujoco")

# What only one engine has, said once at start-up and in docs/rig.md.
DIFFERENCES = {
    "native": "linearised about the exact rest pose; rigid bridle, massless hook, yaw held",
    "mujoco": (
        "nonlinear rigid body; elastic legs (their bounce near 16 Hz reaches the "
        "accelerometer), a hook of 0.2 % of the load, free yaw; about 1.5x the native wall time"
    ),
}


def unknown_engine(engine: object) -> ValueError:
    return ValueError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")


def make_rig(engine: str, params: RigParams, seed: int = 0, unit_backlash_mm: float = 0.0) -> Rig:
    """A rig of ``params`` on ``engine`` ("native" or "mujoco").

    Raises:
        ValueError: an unknown engine, or from the parameters.
        StaticsError: the rig cannot be built (no CoG for the tilt, no equilibrium).
    """
    if engine == "native":
        from cable_rig_sim.physics import CableRig

        return CableRig(params, seed, unit_backlash_mm=unit_backlash_mm)
    if engine == "mujoco":
        from cable_rig_sim.mujoco_rig import MujocoRig

        return MujocoRig(params, seed, unit_backlash_mm=unit_backlash_mm)
    raise unknown_engine(engine)


def make_batch(
    engine: str,
    params: Sequence[RigParams],
    seeds: Sequence[int],
    unit_backlash_mm: Sequence[float] | None = None,
) -> Batch:
    """N rigs on ``engine``, row i of ``params[i]`` with ``seeds[i]``.

    Raises:
        ValueError: an unknown engine, lengths that differ, or from the parameters.
        StaticsError: a rig cannot be built.
    """
    if engine == "native":
        from cable_rig_sim.batch import RigBatch

        return RigBatch(params, seeds, unit_backlash_mm=unit_backlash_mm)
    if engine == "mujoco":
        from cable_rig_sim.mujoco_rig import MujocoBatch

        return MujocoBatch(params, seeds, unit_backlash_mm)
    raise unknown_engine(engine)


def levelling_position_m(rig: Rig) -> np.ndarray:
    """Unit positions [u_x, u_y] (m) at which the table rests level: Newton's method on the
    rig's own statics (`rest_pose_at`), so on either engine its own answer."""
    u = np.zeros(2)
    for _ in range(8):
        tilt = rig.rest_pose_at(u)[0]
        if np.max(np.abs(tilt)) < 1e-12:  # rad: nothing left to gain
            break
        jac = np.column_stack(
            [(rig.rest_pose_at(u + du)[0] - tilt) / 1e-5 for du in np.eye(2) * 1e-5]
        )
        u = u - np.linalg.solve(jac, tilt)
    return u
