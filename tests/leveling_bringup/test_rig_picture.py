"""The rendered picture of the rig (MuJoCo, headless): what it shows, and one line when no
GL context can be had."""

from __future__ import annotations

import ctypes.util
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cable_rig_sim.params import RigParams

pytestmark = pytest.mark.slow  # MuJoCo statics and rendering in child processes

PAPER_START = "initial_tilt_deg:=[5.8,2.7]"


def picture(tmp_path: Path, *args: str, gl: str = "egl") -> subprocess.CompletedProcess:
    env = {**os.environ, "MUJOCO_GL": gl}
    cmd = [sys.executable, "-m", "leveling_bringup.rig_picture", "-o", str(tmp_path / "rig.png")]
    return subprocess.run([*cmd, *args], env=env, capture_output=True, text=True, timeout=180)


def test_the_level_position_is_mujocos_own_and_agrees_with_the_native_statics() -> None:
    from cable_rig_sim.engines import levelling_position_m
    from cable_rig_sim.mujoco_rig import MujocoRig
    from cable_rig_sim.physics import CableRig

    params = RigParams(initial_tilt_deg=(5.8, 2.7))
    rig = MujocoRig(params)
    u = levelling_position_m(rig)
    tilt, tensions = rig.rest_pose_at(u)
    assert np.max(np.abs(tilt)) < 1e-7
    # The native engine's statics put the table level at the same unit positions, with
    # the same leg tensions: leg B carries nothing there, on both engines.
    native_tilt, native_tensions = CableRig(params).rest_pose_at(u)
    assert np.max(np.abs(native_tilt)) < np.radians(0.005)
    np.testing.assert_allclose(tensions, native_tensions, rtol=0, atol=0.01)
    assert tensions[1] == 0.0 and np.all(np.delete(tensions, 1) > 100.0)
    assert np.allclose(u, (-0.028151, -0.061167), atol=2e-5)  # docs/rig.md, the table


@pytest.mark.skipif(ctypes.util.find_library("EGL") is None, reason="no libEGL here")
def test_a_picture_of_the_start_and_the_levelled_rig(tmp_path: Path) -> None:
    done = picture(tmp_path, "-p", PAPER_START)
    assert done.returncode == 0, done.stderr
    import matplotlib.image

    image = matplotlib.image.imread(tmp_path / "rig.png")
    height, width = image.shape[:2]
    assert width > 1.8 * height  # two frames side by side
    left, right = image[:, : width // 2, :3], image[:, width // 2 :, :3]
    # Each frame shows something (not a blank context), and the two differ: the table moved.
    assert left.std() > 0.05 and right.std() > 0.05
    assert np.abs(left - right).mean() > 1e-3


def test_bad_parameters_are_one_line_and_exit_2(tmp_path: Path) -> None:
    done = picture(tmp_path, "-p", "no_such_param:=1")
    assert done.returncode == 2
    assert done.stderr.strip().startswith("rig_picture: -p 'no_such_param:=1'")
    assert "\n" not in done.stderr.strip()
    done = picture(tmp_path, "--units-mm", "nan", "0")
    assert done.returncode == 2 and "--units-mm must be finite" in done.stderr


@pytest.mark.skipif(ctypes.util.find_library("OSMesa") is not None, reason="OSMesa is here")
def test_without_a_gl_context_it_says_so_in_one_line(tmp_path: Path) -> None:
    done = picture(tmp_path, "--units-mm", "0", "0", gl="osmesa")
    assert done.returncode == 3
    assert done.stderr.strip().startswith("rig_picture: no GL context (")
    assert "\n" not in done.stderr.strip() and not (tmp_path / "rig.png").exists()
