"""The simulated manual-adjustment session: the operator, the bag it records, the pairs in it."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from leveling_bag.reader import BagReader
from leveling_evaluation.manual_session import (
    LOG_NAME,
    START_EPOCH_NS,
    TOPICS,
    Adjustment,
    OperatorParams,
    SessionConfig,
    main,
    record_session,
    simulate_session,
)
from leveling_training.pairs import Extraction, extract_pairs, read_bag_series

pytestmark = pytest.mark.slow  # simulated manual sessions of many adjustments

# A hurried operator now and then, so that the session holds starts to reject.
OPERATOR = OperatorParams(impatience=0.2)
Emitted = list[tuple[str, float, tuple[float, ...]]]


def _record(out: Path, config: SessionConfig, seed: int) -> tuple[list[Adjustment], Emitted]:
    emitted: Emitted = []
    adjustments = record_session(out, config, OPERATOR, seed, tap=lambda *m: emitted.append(m))
    return adjustments, emitted


STRETCH = 10  # adjustments per stretch of the session most tests read


@pytest.fixture(scope="module")
def session(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[Adjustment], Emitted]:
    """30 adjustments, the recorder paused while weights are changed (the shipped bag's way),
    run as three stretches side by side (the study's way)."""
    out = tmp_path_factory.mktemp("session") / "manual"
    config = SessionConfig(adjustments=30, stretch_adjustments=STRETCH)
    adjustments, emitted = _record(out, config, seed=11)
    return out, adjustments, emitted


def _extract(bag: Path) -> tuple[Extraction, float]:
    """The pairs of a bag and the bag's start in sim seconds (pair times count from it)."""
    with BagReader(bag) as reader:
        start_s = (reader.start_ns - START_EPOCH_NS) * 1e-9
    return extract_pairs(*read_bag_series(bag)), start_s


def _match(extraction: Extraction, start_s: float, adjustments: list[Adjustment]) -> dict:
    """Adjustment index -> its pair, matched by the time of the first motion."""
    firsts = np.array([a.t_first_motion_s for a in adjustments])
    matched = {}
    for pair in extraction.pairs:
        # The first moving joint-state sample is at most one period (0.1 s) after the jog.
        delay = start_s + pair.t_first_motion_s - firsts
        k = int(np.argmin(np.where(delay >= 0, delay, np.inf)))
        assert 0 <= delay[k] <= 0.1 + 1e-6, pair
        assert k not in matched
        matched[k] = pair
    return matched


def test_deterministic_per_seed() -> None:
    def run(seed: int) -> tuple[list[Adjustment], Emitted]:
        emitted: Emitted = []
        config = SessionConfig(adjustments=3)
        return simulate_session(config, OPERATOR, seed, lambda *m: emitted.append(m)), emitted

    first, again, other = run(5), run(5), run(6)
    assert first == again
    assert first[1] != other[1]
    assert first[0][0].payload_mass_kg != other[0][0].payload_mass_kg


def _run(config: SessionConfig, seed: int) -> tuple[list[Adjustment], Emitted]:
    emitted: Emitted = []
    return simulate_session(config, OPERATOR, seed, lambda *m: emitted.append(m)), emitted


def test_a_stretch_beside_others_is_the_same_stretch_alone() -> None:
    """The first stretch of a split session is the session's start, message for message:
    the batch rows do not interact, and the later stretches draw from streams of their own."""
    alone, alone_messages = _run(SessionConfig(adjustments=2), seed=4)
    split, split_messages = _run(SessionConfig(adjustments=6, stretch_adjustments=2), seed=4)
    assert repr(split[:2]) == repr(alone)  # repr: NaN times compare equal
    assert split_messages[: len(alone_messages)] == alone_messages
    assert [a.index for a in split] == list(range(6))
    assert len({a.payload_mass_kg for a in split}) == 6


def test_stretches_follow_one_another_with_the_units_recentred_in_a_pause(
    session: tuple[Path, list[Adjustment], Emitted],
) -> None:
    _, adjustments, emitted = session
    times = [t for _, t, _ in emitted]
    assert times == sorted(times)
    starts = [a.t_read_start_s for a in adjustments]
    assert starts == sorted(starts) and [a.index for a in adjustments] == list(range(30))
    joints = [(t, v[:2]) for kind, t, v in emitted if kind == "joint_states"]
    for a in adjustments[STRETCH::STRETCH]:  # a later stretch's first adjustment
        assert a.u_start_mm == (0.0, 0.0)
        previous = adjustments[a.index - 1]
        k = next(i for i, j in enumerate(joints) if j[0] > previous.t_end_s and j[1] == (0, 0))
        # The previous stretch's last sample has the units where it left them, and the next
        # one comes after a weight change (10-16 s): the re-centring went unrecorded.
        np.testing.assert_allclose(
            joints[k - 1][1], np.multiply(previous.u_end_mm, 1e-3), atol=1e-15
        )
        assert joints[k][0] - joints[k - 1][0] >= 10.0


def test_a_stretch_size_below_zero_is_refused() -> None:
    with pytest.raises(ValueError, match="stretch_adjustments"):
        SessionConfig(stretch_adjustments=-1)


def test_every_adjustment_ends_level_within_the_operators_tolerance(
    session: tuple[Path, list[Adjustment], Emitted],
) -> None:
    _, adjustments, _ = session
    for a in adjustments:
        assert not a.gave_up and a.jogs >= 1
        assert 0.1 <= a.tolerance_deg <= 0.3
        assert np.abs(a.final_read_deg).max() <= a.tolerance_deg  # what the operator saw
        # Residual rocking and noise fool the operator's last read a little.
        assert np.abs(a.final_rest_deg).max() <= a.tolerance_deg + 0.1, a
        # The operator's pair is a noisy version of what levelling needed.
        assert np.abs(np.subtract(a.u_change_mm, a.u_level_change_mm)).max() < 6.0, a


def test_payloads_cover_the_ranges_and_the_units_stay_within_stroke(
    session: tuple[Path, list[Adjustment], Emitted],
) -> None:
    _, adjustments, _ = session
    config = SessionConfig()
    for a in adjustments:
        assert config.mass_range_kg[0] <= a.payload_mass_kg <= config.mass_range_kg[1]
        assert 0.1 <= -a.cog_offset_m[2] <= 0.5
        tilt = np.abs(a.theta_rest_start_deg)
        assert tilt.max() <= 6.0 + 1e-6 and tilt.max() >= 1.0 - 1e-6
        assert np.abs(a.u_end_mm).max() < 150.0 - 10.0
    starts = np.array([a.theta_rest_start_deg for a in adjustments])
    assert (starts < -2).any(axis=0).all() and (starts > 2).any(axis=0).all()
    assert sum(a.impatient for a in adjustments) >= 2


def test_rosbags_reads_every_message_with_exact_content(
    session: tuple[Path, list[Adjustment], Emitted],
) -> None:
    """rosbags rejects CDR of the wrong size, so this proves the bytes exact, message by message."""
    from rosbags.highlevel import AnyReader

    bag, _, emitted = session
    kinds = {name: kind for kind, (name, _) in TOPICS.items()}
    got: Emitted = []
    with AnyReader([bag]) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == dict(TOPICS.values())
        for conn, log_ns, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            kind = kinds[conn.topic]
            t_s = (log_ns - START_EPOCH_NS) * 1e-9
            if kind == "position_commands":
                assert msg.layout.dim == []
                got.append((kind, t_s, tuple(msg.data.tolist())))
                continue
            stamp_ns = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
            assert stamp_ns == log_ns
            if kind == "joint_states":
                assert msg.name == ["unit_x", "unit_y"] and len(msg.effort) == 0
                got.append((kind, t_s, (*msg.position.tolist(), *msg.velocity.tolist())))
            else:
                assert msg.header.frame_id == "payload" and msg.vector.z == 0.0
                got.append((kind, t_s, (msg.vector.x, msg.vector.y)))
    assert Counter(k for k, _, _ in got) == Counter(k for k, _, _ in emitted)
    order = lambda m: (m[1], m[0])  # noqa: E731  (the bag orders by time only)
    for (k1, t1, v1), (k2, t2, v2) in zip(
        sorted(got, key=order), sorted(emitted, key=order), strict=True
    ):
        assert (k1, v1) == (k2, v2)
        assert abs(t1 - t2) < 1e-9


def test_extraction_recovers_the_operators_pairs(
    session: tuple[Path, list[Adjustment], Emitted],
) -> None:
    bag, adjustments, _ = session
    extraction, start_s = _extract(bag)
    matched = _match(extraction, start_s, adjustments)
    hurried = {a.index for a in adjustments if a.impatient}
    patient = {a.index for a in adjustments} - hurried
    # Every hurried adjustment is rejected as unsettled; nearly every patient one gives its
    # pair (the operator's "steady" look is a little looser than the extraction's test).
    assert not hurried & set(matched) and len(set(matched) & patient) >= 0.9 * len(patient)
    assert sum(extraction.rejected.values()) == extraction.rejected["unsettled_start"]
    assert len(matched) + extraction.rejected["unsettled_start"] == len(adjustments)
    for k, pair in matched.items():
        a = adjustments[k]
        # u: joint-state positions at rest are exact.
        np.testing.assert_allclose(pair.u_mm, a.u_change_mm, atol=1e-9)
        assert pair.motions == a.jogs
        # theta: a 1.5 s mean of 0.03 deg noise, 0.01 deg steps and residual rocking, over
        # a slightly different window than the operator's look.
        assert np.abs(np.subtract(pair.theta_deg, a.theta_read_deg)).max() < 0.1
        assert np.abs(np.subtract(pair.theta_deg, a.theta_rest_start_deg)).max() < 0.2


def test_extraction_with_the_recorder_running_through_weight_changes(tmp_path: Path) -> None:
    """Then the weight change falls inside a rest: the reading's jump separates the pairs."""
    config = SessionConfig(adjustments=6, record_weight_changes=True)
    adjustments, _ = _record(tmp_path / "continuous", config, seed=3)
    extraction, start_s = _extract(tmp_path / "continuous")
    matched = _match(extraction, start_s, adjustments)
    assert len(matched) + extraction.rejected["unsettled_start"] == len(adjustments)
    assert {a.index for a in adjustments if a.impatient}.isdisjoint(matched)
    assert len(matched) >= 5
    for k, pair in matched.items():
        np.testing.assert_allclose(pair.u_mm, adjustments[k].u_change_mm, atol=1e-9)


def test_log_and_bag_layout(session: tuple[Path, list[Adjustment], Emitted]) -> None:
    bag, adjustments, _ = session
    assert sorted(p.name for p in bag.iterdir()) == sorted(
        [LOG_NAME, "manual_0.mcap", "metadata.yaml"]
    )
    rows = (bag / LOG_NAME).read_text().splitlines()
    assert len(rows) == 1 + len(adjustments)
    assert rows[0].startswith("index,payload_mass_kg,cog_offset_m_x,cog_offset_m_y,cog_offset_m_z")
    with BagReader(bag) as reader:
        assert reader.compression == {"zstd"}
        assert reader.counts["/rig/position_commands"] == sum(a.jogs for a in adjustments)


def test_cli_refuses_an_existing_bag(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "bag").mkdir()
    (tmp_path / "bag" / "x").write_text("")
    assert main(["--out", str(tmp_path / "bag"), "--adjustments", "1"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "exists already" in err
