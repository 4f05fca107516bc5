"""The MuJoCo plant against the native one and the physics note (docs/rig.md "Two engines")."""

from __future__ import annotations

import ast
import copy
import pickle
from pathlib import Path

import numpy as np
import pytest

from cable_rig_sim.mujoco_rig import MujocoRig
from cable_rig_sim.params import RigParams
from cable_rig_sim.physics import CableRig
from tests.cable_rig_sim import crossval

PACKAGE = Path(__file__).resolve().parents[2] / "cable_rig_sim" / "cable_rig_sim"
# What the MuJoCo engine may share with the native one: parameters and the units' loop.
SHARED = {
    "cable_rig_sim.params",
    "cable_rig_sim.actuators",
    "cable_rig_sim.mujoco_model",
    "cable_rig_sim.scene",  # a data class, no physics
}


@pytest.fixture(scope="module")
def figures() -> dict[str, crossval.Figures]:
    return {engine: crossval.figures(engine) for engine in crossval.ENGINES}


@pytest.mark.parametrize("module", ["mujoco_rig.py", "mujoco_model.py"])
def test_the_mujoco_engine_imports_no_native_physics(module: str) -> None:
    tree = ast.parse((PACKAGE / module).read_text())
    imported = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module == "cable_rig_sim":
            imported |= {f"cable_rig_sim.{a.name}" for a in node.names}  # from pkg import mod
        elif isinstance(node, ast.ImportFrom):
            imported.add(node.module or "")
    imported |= {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    ours = {m for m in imported if m and m.startswith("cable_rig_sim")}
    assert ours <= SHARED


def test_static_gain_agrees_with_the_native_engine_and_the_note(
    figures: dict[str, crossval.Figures],
) -> None:
    nat, mj = figures["native"], figures["mujoco"]
    for z, k in mj.gain_by_depth.items():
        assert k == pytest.approx(nat.gain_by_depth[z], rel=0.03)
        note = crossval.note_gain_mm_per_deg(RigParams(cog_offset_m=(0.0, 0.0, -z)))
        assert k == pytest.approx(note, rel=0.03)
    for m, k in mj.gain_by_mass.items():
        assert k == pytest.approx(nat.gain_by_mass[m], rel=0.03)
    assert mj.cross_coupling < 0.01
    assert np.allclose(mj.cog_for_start_m, nat.cog_for_start_m, rtol=0.03)
    assert np.allclose(mj.levelling_mm, nat.levelling_mm, rtol=0.03)
    assert np.allclose(mj.levelling_mm, (-28.0, -60.0), rtol=0.03)


def test_both_engines_slacken_the_same_leg_and_agree_on_the_tilt(
    figures: dict[str, crossval.Figures],
) -> None:
    nat, mj = figures["native"], figures["mujoco"]
    slack = [np.asarray(f.slack_tension_n) < 1e-6 for f in (nat, mj)]
    assert slack[0].sum() == 1 and np.array_equal(slack[0], slack[1])
    assert np.abs(np.subtract(mj.slack_tilt_deg, nat.slack_tilt_deg)).max() < 0.05


def test_modes_and_the_inclinometers_view_of_rocking_agree(
    figures: dict[str, crossval.Figures],
) -> None:
    nat, mj = figures["native"], figures["mujoco"]
    assert np.allclose(mj.modes_hz, nat.modes_hz, rtol=0.05)
    # The sensor sees rocking amplified (mount above the CoG): docs/rig.md gives 4.2.
    assert mj.rocking_ratio == pytest.approx(nat.rocking_ratio, rel=0.10)
    assert mj.rocking_ratio > 3.0


def test_true_tilt_after_a_20_mm_move_agrees() -> None:
    native, mujoco = (crossval.step_response_deg(m) for m in (CableRig, MujocoRig))
    rms_deg = float(np.sqrt(np.mean((native - mujoco) ** 2)))
    print(f"20 mm move, 20 s: RMS difference of the true tilt {rms_deg:.4f} deg")
    # The move tilts theta_y by 1.9 deg: a wrong sign would differ by about 4 deg, a gain
    # off by 3 % by about 0.05 deg, a missing rocking mode by its 0.03 deg amplitude.
    assert np.ptp(mujoco[:, 1]) > 1.8
    assert rms_deg < 0.02


@pytest.mark.parametrize("engine", [CableRig, MujocoRig])
def test_the_accelerometer_reads_the_mounts_motion_while_the_units_move(engine: type) -> None:
    """Each engine's accelerometer equals the specific force of its mount's own motion
    while both units move at full speed. MuJoCo's reading taken after its steps was up to
    0.038 m/s^2 (0.2 deg) off on average here: the engine gap of docs/rig.md."""
    error = crossval.reading_error_m_s2(engine)
    assert np.abs(error.mean(axis=0)).max() < 0.002  # m/s^2: 0.012 deg
    assert np.abs(error).max() < 0.01


def test_a_payload_change_keeps_the_motion_and_a_copy_runs_on_its_own() -> None:
    rig = MujocoRig(RigParams(initial_tilt_deg=(5.8, 2.7)))
    rig.command([-0.028, -0.061])
    for _ in range(50):
        rig.step(0.01)
    twin = copy.deepcopy(rig)
    tilt = rig.true_tilt_rad
    rig.set_payload(added_weights=[(5.0, 0.4, 0.2, 0.0)])
    assert np.allclose(rig.true_tilt_rad, tilt)  # the change does not teleport the table
    assert not np.allclose(rig.rest_tilt_rad, twin.rest_tilt_rad, atol=1e-3)
    for _ in range(50):
        rig.step(0.01)
        twin.step(0.01)
    assert not np.allclose(rig.true_tilt_rad, twin.true_tilt_rad)
    assert np.allclose(twin.unit_pos_m, rig.unit_pos_m)


def test_a_copy_and_an_unpickled_rig_step_as_the_original_does() -> None:
    """Bit for bit, with the units moving: a copy steps its own model, not the original's
    or a detached copy of its arrays."""
    rig = MujocoRig(RigParams(initial_tilt_deg=(5.8, 2.7)))
    rig.command([-0.028, -0.061])
    for _ in range(20):
        rig.step(0.01)
    copies = [copy.deepcopy(rig), pickle.loads(pickle.dumps(rig))]
    for _ in range(30):
        for r in (rig, *copies):
            r.step(0.01)
    assert 0.0 < abs(rig.unit_pos_m[0]) < 0.028  # still moving
    for twin in copies:
        np.testing.assert_array_equal(twin.true_tilt_rad, rig.true_tilt_rad)
        np.testing.assert_array_equal(twin.specific_force_m_s2, rig.specific_force_m_s2)
        np.testing.assert_array_equal(twin.model.site_pos, rig.model.site_pos)
        assert twin.model.site_pos is not rig.model.site_pos


def test_commands_are_checked_as_on_the_native_engine() -> None:
    rig = MujocoRig(RigParams())
    with pytest.raises(ValueError, match="2 targets"):
        rig.command([0.0])
    with pytest.raises(ValueError, match="finite"):
        rig.command([np.nan, 0.0])
    assert rig.command([1.0, -1.0]).tolist() == [0.15, -0.15]


def test_the_written_mjcf_opens_in_mujoco_at_rest(tmp_path: Path) -> None:
    import mujoco

    from cable_rig_sim import mjcf_cli

    out = tmp_path / "rig.xml"
    assert mjcf_cli.main(["-o", str(out), "-p", "initial_tilt_deg:=[5.8, 2.7]"]) == 0
    model = mujoco.MjModel.from_xml_path(str(out))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("rest").id)
    mujoco.mj_forward(model, data)
    weight_n = 50.0 * 9.81
    assert np.abs(data.qfrc_passive - data.qfrc_bias).max() < 1e-6 * weight_n  # at rest
    assert mjcf_cli.main(["-p", "no_such_field:=1"]) == 2
