"""A picture of the rig on the MuJoCo engine, at its start tilt and levelled (headless, EGL).

    python -m leveling_bringup.rig_picture -o rig.png -p initial_tilt_deg:=[5.8,2.7]
    python -m leveling_bringup.rig_picture -o rig.png --units-mm -28.2 -61.2

Left: the rig at rest with both units at 0. Right: after the units have moved to
``--units-mm`` (default: where MuJoCo's own statics put the table level) and the load has
swung for a while; a translucent green plate marks level through the table's centre.
Parameters as for ``cable-rig-sim-mjcf``. `leveling-demo` runs this in a child process
beside its plot, so that a machine without a GL context costs one line, never the demo.
Exit status: 0 written, 2 bad input, 3 no GL context.
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import io
import os
import sys
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from cable_rig_sim.mujoco_rig import MujocoRig

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported: no display needed

WIDTH_PX, HEIGHT_PX = 640, 560
SWING_S = 12.0  # simulated time after the units arrive, before the levelled frame
LEVEL_RGBA = (0.2, 0.85, 0.3, 0.35)


def _frame(renderer: Any, rig: MujocoRig) -> np.ndarray:
    """One frame of the rig as it is now, from a fixed free camera (RGB, uint8)."""
    import mujoco

    r = renderer
    camera = mujoco.MjvCamera()
    table = rig.model.body("table").id
    camera.lookat[:] = rig.data.xpos[table] + np.array([0.0, 0.0, 0.35])
    camera.distance, camera.azimuth, camera.elevation = 2.9, 125.0, -18.0
    r.update_scene(rig.data, camera)
    scene = r.scene
    if scene.ngeom < scene.maxgeom:  # the level reference, drawn into the scene only
        mujoco.mjv_initGeom(
            scene.geoms[scene.ngeom],
            mujoco.mjtGeom.mjGEOM_BOX,
            np.array([0.62, 0.42, 0.0015]),
            rig.data.xpos[table],
            np.eye(3).ravel(),
            np.array(LEVEL_RGBA, dtype=np.float32),
        )
        scene.ngeom += 1
    image: np.ndarray = r.render()
    return image


def render(rig: MujocoRig, units_m: np.ndarray, path: Path) -> None:
    """The two frames side by side, titled with the true tilt, as a PNG at ``path``.

    Raises:
        RuntimeError: no GL context could be made (MuJoCo's or EGL's message).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import mujoco

    renderer, why = None, ""
    # A renderer that finds no GL context warns, and its half-made self fails again when
    # destroyed: keep that out of the one line that says why.
    with contextlib.redirect_stderr(io.StringIO()), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            renderer = mujoco.Renderer(rig.model, HEIGHT_PX, WIDTH_PX)
        except Exception as error:  # EGL, OSMesa and GLFW each fail in their own way
            why = f"no GL context ({type(error).__name__}: {error})"
        gc.collect()
    if renderer is None:
        raise RuntimeError(why)
    try:
        start_tilt = np.degrees(rig.true_tilt_rad)
        start = _frame(renderer, rig)
        rig.command(units_m)
        travel_s = float(np.max(np.abs(units_m))) / rig.params.unit_speed_limit_mps
        for _ in range(round((travel_s + SWING_S) / 0.01)):
            rig.step(0.01)
        end = _frame(renderer, rig)
    finally:
        renderer.close()
    end_tilt = np.degrees(rig.true_tilt_rad)
    fig, axes = plt.subplots(1, 2, figsize=(2 * WIDTH_PX / 100, HEIGHT_PX / 100 + 0.6), dpi=100)
    mm = 1e3 * np.asarray(units_m)
    titles = (
        f"start: units (0, 0) mm, tilt ({start_tilt[0]:+.2f}, {start_tilt[1]:+.2f}) deg",
        f"levelled: units ({mm[0]:+.1f}, {mm[1]:+.1f}) mm, tilt "
        f"({end_tilt[0]:+.2f}, {end_tilt[1]:+.2f}) deg",
    )
    for ax, image, title in zip(axes, (start, end), titles, strict=True):
        ax.imshow(image)
        ax.set_title(title, fontsize=10)
        ax.axis("off")
    fig.suptitle("The rig on the MuJoCo engine (green: level through the table's centre)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m leveling_bringup.rig_picture", description=__doc__.split("\n\n")[0]
    )
    ap.add_argument("-o", "--output", type=Path, required=True, help="PNG file")
    ap.add_argument("--params-file", type=Path, action="append", default=[], help="ROS YAML")
    ap.add_argument("-p", dest="overrides", action="append", default=[], help="NAME:=VALUE")
    ap.add_argument(
        "--units-mm",
        type=float,
        nargs=2,
        metavar=("UX", "UY"),
        default=None,
        help="unit positions of the levelled frame (default: MuJoCo's level position)",
    )
    args = ap.parse_args(argv)
    import yaml

    from cable_rig_sim.mjcf_cli import rig_values
    from cable_rig_sim.params import StaticsError
    from cable_rig_sim.ros_params import to_rig_params

    try:
        params = to_rig_params(rig_values(args.params_file, args.overrides))
        if args.units_mm is not None and not np.all(np.isfinite(args.units_mm)):
            raise ValueError(f"--units-mm must be finite, got {args.units_mm}")
        from cable_rig_sim.engines import levelling_position_m
        from cable_rig_sim.mujoco_rig import MujocoRig

        rig = MujocoRig(params)
        units_m = (
            levelling_position_m(rig) if args.units_mm is None else 1e-3 * np.array(args.units_mm)
        )
        stroke = params.unit_stroke_m
        units_m = np.clip(units_m, -stroke, stroke)
    except (OSError, yaml.YAMLError, ValueError, StaticsError, np.linalg.LinAlgError) as e:
        print(f"rig_picture: {e}", file=sys.stderr)
        return 2
    try:
        render(rig, units_m, args.output)
    except RuntimeError as e:
        print(f"rig_picture: {e}", file=sys.stderr)
        return 3
    print(f"wrote {args.output}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
