"""``cable-rig-sim-mjcf``: write the MuJoCo model of a rig, to open in MuJoCo's own viewer.

    cable-rig-sim-mjcf -o rig.xml --params-file cable_rig_sim.yaml -p initial_tilt_deg:=[5.8,2.7]
    python -m mujoco.viewer --mjcf=rig.xml      # keyframe "rest": the static equilibrium

Parameters are the rig node's RigParams (docs/rig.md), in ROS form, from YAML files
(``ros__parameters`` of ``/**`` or ``cable_rig_sim``) and ``-p NAME:=VALUE`` (YAML values).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path
from typing import Any

import yaml

from cable_rig_sim.params import RigParams, StaticsError
from cable_rig_sim.ros_params import to_rig_params


def _ros_form(value: Any) -> Any:
    """A RigParams default as the ROS parameter holds it (None and () as [], flat weights)."""
    if value is None:
        return []
    if isinstance(value, tuple):
        return [x for v in value for x in (v if isinstance(v, tuple) else (v,))]
    return value


def rig_values(params_files: list[Path], overrides: list[str]) -> dict[str, Any]:
    """RigParams values in ROS form: defaults, then each file, then each NAME:=VALUE."""
    values = {f.name: _ros_form(f.default) for f in dataclasses.fields(RigParams)}
    for path in params_files:
        doc = yaml.safe_load(path.read_text()) or {}
        for node in ("/**", "cable_rig_sim", "/cable_rig_sim"):
            given = (doc.get(node) or {}).get("ros__parameters") or {}
            values.update({k: v for k, v in given.items() if k in values})
    for item in overrides:
        name, sep, text = item.partition(":=")
        if not sep or name not in values:
            raise ValueError(f"-p {item!r}: expected NAME:=VALUE with a RigParams name")
        values[name] = yaml.safe_load(text)
    return values


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="cable-rig-sim-mjcf", description=__doc__.split("\n\n")[0])
    ap.add_argument("-o", "--output", type=Path, default=None, help="file (default: stdout)")
    ap.add_argument("--params-file", type=Path, action="append", default=[], help="ROS YAML")
    ap.add_argument("-p", dest="overrides", action="append", default=[], help="NAME:=VALUE")
    args = ap.parse_args(argv)
    try:
        params = to_rig_params(rig_values(args.params_file, args.overrides))
        from cable_rig_sim.mujoco_rig import MujocoRig  # after the arguments: mujoco is slow

        text = MujocoRig(params).mjcf()
    except (OSError, yaml.YAMLError, ValueError, StaticsError) as e:
        print(f"cable-rig-sim-mjcf: {e}", file=sys.stderr)
        return 2
    if args.output is None:
        sys.stdout.write(text)
    else:
        args.output.write_text(text)
        print(f"wrote {args.output}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
