"""The batched plant: tracked statics against the exact solve and today's table, rows that
equal the same rig alone, per-row random streams, the batched CoG solve and the backlash."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from cable_rig_sim.batch import RigBatch
from cable_rig_sim.params import payload_params
from cable_rig_sim.physics import CableRig, RigParams
from cable_rig_sim.statics import (
    Bridle,
    StaticsTable,
    resolve_cog_offset,
    resolve_cog_offsets,
    rotation_vector_from_up,
    solve_bridle,
    solve_statics,
)


def payloads(n: int, seed: int = 1) -> list[RigParams]:
    """Distinct payloads: mass, CoG (some far off-centre), a few with slider masses."""
    rng = np.random.default_rng(seed)
    return [
        RigParams(
            payload_mass_kg=float(rng.uniform(20.0, 200.0)),
            cog_offset_m=(
                float(rng.uniform(-0.05, 0.05)),
                float(rng.uniform(-0.05, 0.05)),
                float(-rng.uniform(0.1, 0.5)),
            ),
            slider_mass_kg=float(rng.choice([0.0, 2.0, 5.0])),
        )
        for _ in range(n)
    ]


@pytest.mark.slow  # 24 s of eight rigs with a full statics solve at every step
def test_tracked_statics_stay_on_the_exact_equilibrium_across_the_stroke() -> None:
    # Random moves over the whole stroke: legs go slack and taut again (the kinks).
    params = payloads(8)
    rig = RigBatch(params, list(range(8)))
    rng = np.random.default_rng(2)
    tables = [StaticsTable(p, tuple(c)) for p, c in zip(params, rig.cog_offsets_m, strict=True)]
    track_err, table_err = [], []
    for k in range(2400):
        if k % 300 == 0:
            rig.command(rng.uniform(-0.15, 0.15, (8, 2)))
        rig.step(0.01)
        exact = rotation_vector_from_up(solve_bridle(rig.bridle, rig.slider).up)
        track_err.append(np.abs(rig.w - exact).max())
        if k % 20 == 0:
            looked_up = np.array([t.rotation(*u) for t, u in zip(tables, rig.slider, strict=True)])
            table_err.append(np.abs(looked_up - exact).max())
    # Newton continuation: within 1e-5 deg of the exact energy minimum at every step (the
    # one-iteration lag while a unit moves at its speed limit), where today's 5 mm table
    # is off by about 0.02 deg at the kinks (this path crosses many).
    assert np.degrees(max(track_err)) < 1e-5
    assert np.degrees(np.median(track_err)) < 1e-6
    assert np.degrees(max(table_err)) > 100 * np.degrees(max(track_err))


def test_tracked_statics_agree_with_todays_table_where_it_is_accurate() -> None:
    p = RigParams(initial_tilt_deg=(5.8, 2.7))
    rig = RigBatch([p], [0])
    table = StaticsTable(p, resolve_cog_offset(p))
    rig.command(np.array([[-0.0282, -0.0612]]))
    worst = 0.0
    for _ in range(800):
        rig.step(0.01)
        worst = max(worst, float(np.abs(rig.w[0] - table.rotation(*rig.slider[0])).max()))
    assert np.degrees(worst) < 0.02  # the table's documented interpolation error


def test_batched_rigs_equal_the_same_rigs_alone() -> None:
    params = [replace(p, wind_force_std_n=3.0 * i) for i, p in enumerate(payloads(5, seed=4))]
    params[1] = replace(params[1], initial_tilt_deg=(4.0, -3.0))
    seeds = [11, 12, 13, 14, 15]
    play_mm = [0.0, 0.5, 0.0, 1.0, 0.0]
    batch = RigBatch(params, seeds, unit_backlash_mm=play_mm)
    alone = [
        CableRig(p, seed=s, unit_backlash_mm=b)
        for p, s, b in zip(params, seeds, play_mm, strict=True)
    ]
    targets = np.random.default_rng(5).uniform(-0.05, 0.05, (5, 2))
    for k in range(600):
        if k == 20:
            batch.command(targets)
            for rig, t in zip(alone, targets, strict=True):
                rig.command(t)
        batch.step(0.01)
        for i, rig in enumerate(alone):
            rig.step(0.01)
            np.testing.assert_allclose(
                batch.true_tilt_rad[i], rig.true_tilt_rad, rtol=0, atol=1e-14
            )
            np.testing.assert_allclose(
                batch.specific_force_m_s2[i], rig.specific_force_m_s2, rtol=0, atol=1e-12
            )
            assert np.array_equal(batch.u[i], rig.unit_pos_m)


def test_a_rows_gusts_depend_only_on_its_own_seed() -> None:
    p = RigParams(wind_force_std_n=5.0)
    small = RigBatch([p, RigParams()], [7, 8])
    large = RigBatch([RigParams(payload_mass_kg=90.0)] * 3 + [p], [1, 2, 3, 7])
    forces = [], []
    for _ in range(300):  # more than one block of draws
        small.step(0.01)
        large.step(0.01)
        forces[0].append(small.force_n[0].copy())
        forces[1].append(large.force_n[3].copy())
    assert np.array_equal(np.array(forces[0]), np.array(forces[1]))
    assert np.std(forces[0]) == pytest.approx(5.0, rel=0.1)
    assert np.all(small.force_n[1] == 0.0)  # no wind, no draws


def test_a_payload_change_of_one_row_leaves_the_others_exactly_as_they_were() -> None:
    """One row swaps its payload mid-run (a rebuilt batch adopting the old one for that row);
    another row, moving its units meanwhile, stays bit for bit the same rig alone."""
    params = payloads(2, seed=6)
    batch, alone = RigBatch(params, [5, 6]), RigBatch(params[:1], [5])
    targets = np.array([[0.01, -0.02], [-0.03, 0.02]])
    batch.command(targets)
    alone.command(targets[:1])
    new_cog = (0.01, 0.02, -0.3)
    for k in range(600):
        if k == 100:
            old = batch
            changed = [
                params[0],
                payload_params(params[1], old.cog_offsets_m[1], cog_offset_m=new_cog),
            ]
            cogs = old.cog_offsets_m.copy()
            cogs[1] = new_cog
            batch = RigBatch(changed, old.seeds, cog_offsets_m=cogs)
            batch.adopt(old, [1])
            swing = np.abs(batch.x[1, 2:4] - batch.w[1]).max()
            assert swing > 1e-3  # the changed row is out of its new equilibrium
        if k == 300:
            batch.command(-targets)
            alone.command(-targets[:1])
        batch.step(0.01)
        alone.step(0.01)
        assert np.array_equal(batch.x[0], alone.x[0]) and np.array_equal(batch.u[0], alone.u[0])


def test_the_statics_of_a_row_do_not_depend_on_the_other_rows() -> None:
    """Each row's Newton stops on its own step, so a row solved among slower ones is the
    same row solved alone, to the bit."""
    params = payloads(6, seed=8)
    cogs = np.array([p.cog_offset_m for p in params])
    bridle = Bridle.of(params, cogs)
    u = np.random.default_rng(2).uniform(-0.1, 0.1, (6, 2))
    together = solve_bridle(bridle, u).hook_m
    for i in range(6):
        one = solve_bridle(bridle.take(np.array([i])), u[i : i + 1]).hook_m
        assert np.array_equal(together[i], one[0])


def test_batched_cog_solve_equals_one_at_a_time() -> None:
    params = [
        RigParams(initial_tilt_deg=(5.8, 2.7)),
        RigParams(payload_mass_kg=20.0, cog_offset_m=(0.0, 0.0, -0.4), initial_tilt_deg=(-3, 1)),
        RigParams(cog_offset_m=(0.01, 0.02, -0.3)),  # no initial tilt: kept as given
        RigParams(added_weights=((5.0, 0.3, 0.0, 0.0),), initial_tilt_deg=(0.5, -6.0)),
    ]
    cogs = resolve_cog_offsets(params)
    for p, cog in zip(params, cogs, strict=True):
        assert cog == pytest.approx(resolve_cog_offset(p), abs=1e-12)
        if p.initial_tilt_deg is not None:
            tilt = np.degrees(solve_statics(p, np.zeros(2), tuple(cog)).tilt_rad[0])
            assert tilt == pytest.approx(p.initial_tilt_deg, abs=1e-8)
    assert tuple(cogs[2]) == (0.01, 0.02, -0.3)


def test_a_reversal_loses_the_backlash_before_the_payload_moves() -> None:
    play_mm = 1.0
    rig = CableRig(RigParams(), unit_backlash_mm=play_mm)
    rig.command([0.01, 0.0])
    for _ in range(300):
        rig.step(0.01)
    # Pushed forward: the slider trails the motor by half the play.
    assert rig.unit_pos_m[0] == pytest.approx(0.01, abs=1e-12)
    assert rig.slider_pos_m[0] == pytest.approx(0.01 - 0.5e-3 * play_mm, abs=1e-12)
    rest = rig.rest_tilt_rad.copy()
    rig.command([0.0, 0.0])  # reverse
    motor, slider, tilt = [], [], []
    for _ in range(300):
        rig.step(0.01)
        motor.append(rig.unit_pos_m[0])
        slider.append(rig.slider_pos_m[0])
        tilt.append(rig.rest_tilt_rad[1])
    motor, slider, tilt = np.array(motor), np.array(slider), np.array(tilt)
    taken_up = 0.01 - motor >= play_mm * 1e-3 - 1e-12
    # Until the motor has turned back through the whole play, slider and rest pose stay put.
    assert np.all(slider[~taken_up] == slider[0]) and np.all(tilt[~taken_up] == rest[1])
    assert (~taken_up).sum() > 10  # the dead time of the reversal is there
    # Then the slider follows at play/2 on the other side, and the payload moves.
    assert slider[-1] == pytest.approx(0.5e-3 * play_mm, abs=1e-12)
    assert abs(np.degrees(tilt[-1] - rest[1])) > 0.5


def test_no_backlash_by_default_and_it_is_validated() -> None:
    rig = CableRig(RigParams())
    rig.command([0.005, -0.005])
    for _ in range(200):
        rig.step(0.01)
    assert np.array_equal(rig.slider_pos_m, rig.unit_pos_m)
    with pytest.raises(ValueError, match="unit_backlash_mm"):
        CableRig(RigParams(), unit_backlash_mm=-0.1)
    with pytest.raises(ValueError, match="unit_backlash_mm"):
        RigBatch([RigParams()], [0], unit_backlash_mm=[20.0])


def test_a_batch_refuses_mixed_physics_steps() -> None:
    with pytest.raises(ValueError, match="physics_dt_s"):
        RigBatch([RigParams(), RigParams(physics_dt_s=0.001)], [0, 1])
