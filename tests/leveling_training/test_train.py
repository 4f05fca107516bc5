"""Pair extraction on hand-made recordings, t2fnn-train end to end, bad bags, the shipped model."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from leveling_evaluation.manual_session import (
    OperatorParams,
    SessionConfig,
    record_session,
)
from leveling_training.pairs import (
    AngleSeries,
    JointSeries,
    extract_pairs,
    read_bag_series,
)
from leveling_training.train import PAPER_START_ANGLES_DEG, main
from t2fnn_core import IT2FNN

REPO = Path(__file__).resolve().parents[2]
SHIPPED_BAG = REPO / "bags" / "manual_session"
SHIPPED_MODEL = (
    REPO / "leveling_controller" / "leveling_controller" / "models" / "t2fnn_trained.json"
)


# ----------------------------------------------------------------------- hand-made recordings
def _series(*segments: tuple) -> tuple[AngleSeries, JointSeries]:
    """Angles and joint states at 10 Hz from segments, in order:

    ("rest", seconds, theta_deg) or ("rest", seconds, theta_deg, wobble_deg): units still;
    ("move", seconds, delta_mm): both units ramp by delta; ("gap", seconds): nothing recorded.
    A rest's reading may be a pair of angles or a function of the time in the rest.
    """
    at, theta, jt, pos, vel = [], [], [], [], []
    t, u = 0.0, np.zeros(2)
    for seg in segments:
        kind, seconds = seg[0], seg[1]
        n = round(seconds * 10)
        if kind == "gap":
            t += seconds
            continue
        for k in range(n):
            tk = t + 0.1 * k
            if kind == "rest":
                reading = seg[2](0.1 * k) if callable(seg[2]) else seg[2]
                at.append(tk)
                theta.append(reading)
                v = np.zeros(2)
            else:
                v = np.asarray(seg[2]) * 1e-3 / seconds
                u = u + v * 0.1
                at.append(tk)
                theta.append((0.0, 0.0))
            jt.append(tk)
            pos.append(u.copy())
            vel.append(v)
        t += 0.1 * n
    angles = AngleSeries(np.array(at), np.array(theta, float))
    return angles, JointSeries(np.array(jt), np.array(pos), np.array(vel))


def _rejected(extraction: object) -> dict[str, int]:
    return {k: v for k, v in extraction.rejected.items() if v}  # type: ignore[attr-defined]


def test_a_clean_adjustment_gives_its_pair() -> None:
    ex = extract_pairs(
        *_series(("rest", 4, (2.0, -3.0)), ("move", 3, (30.0, -20.0)), ("rest", 4, (0.1, -0.1)))
    )
    assert _rejected(ex) == {}
    (pair,) = ex.pairs
    assert pair.theta_deg == pytest.approx((2.0, -3.0))
    assert pair.u_mm == pytest.approx((30.0, -20.0))
    assert pair.motions == 1
    assert pair.t_first_motion_s == pytest.approx(4.0)
    assert pair.t_end_s == pytest.approx(7.0)


def test_jogs_and_trims_of_one_payload_make_one_pair() -> None:
    ex = extract_pairs(
        *_series(
            ("rest", 4, (2.0, -3.0)),
            ("move", 3, (30.0, -20.0)),
            ("rest", 4, (0.9, 0.2)),  # not level yet: jog again
            ("move", 1, (2.0, -3.0)),
            ("rest", 4, (0.4, 0.1)),  # reads level, but the operator trims anyway
            ("move", 0.5, (0.5, -0.5)),
            ("rest", 4, (0.05, 0.0)),
        )
    )
    assert _rejected(ex) == {}
    (pair,) = ex.pairs
    assert pair.u_mm == pytest.approx((32.5, -23.5))
    assert pair.motions == 3


def test_a_weight_change_inside_a_rest_separates_two_pairs() -> None:
    def level_then_new_payload(t: float) -> tuple[float, float]:
        return (0.1, 0.0) if t < 4 else (-4.0, 1.5)

    ex = extract_pairs(
        *_series(
            ("rest", 4, (2.0, -3.0)),
            ("move", 3, (30.0, -20.0)),
            ("rest", 10, level_then_new_payload),
            ("move", 2, (-15.0, 45.0)),
            ("rest", 4, (0.0, 0.1)),
        )
    )
    assert _rejected(ex) == {}
    assert [p.theta_deg for p in ex.pairs] == [
        pytest.approx((2.0, -3.0)),
        pytest.approx((-4.0, 1.5)),
    ]
    assert [p.u_mm for p in ex.pairs] == [
        pytest.approx((30.0, -20.0)),
        pytest.approx((-15.0, 45.0)),
    ]


@pytest.mark.parametrize(
    ("segments", "reason"),
    [
        # The operator jogs while the payload still rocks.
        (
            (
                ("rest", 4, lambda t: (2.0 + 0.5 * np.sin(11.0 * t), -3.0)),
                ("move", 3, (30.0, -20.0)),
                ("rest", 4, (0.1, 0.1)),
            ),
            "unsettled_start",
        ),
        # A jog from a level payload, outside any adjustment.
        (
            (("rest", 4, (0.2, 0.1)), ("move", 1, (3.0, 0.0)), ("rest", 4, (0.1, 0.3))),
            "no_tilted_start",
        ),
        # The recorder pauses in the middle of a motion.
        (
            (
                ("rest", 4, (2.0, -3.0)),
                ("move", 2, (20.0, -10.0)),
                ("gap", 5),
                ("move", 1, (5.0, 0.0)),
                ("rest", 4, (0.1, 0.1)),
            ),
            "incomplete",
        ),
        # The recording ends before the payload reads level.
        (
            (("rest", 4, (2.0, -3.0)), ("move", 2, (20.0, -10.0)), ("rest", 4, (1.0, -1.0))),
            "incomplete",
        ),
        # Weights changed before it was level: the reading jumps while the units stand.
        (
            (
                ("rest", 4, (2.0, -3.0)),
                ("move", 2, (20.0, -10.0)),
                ("rest", 8, lambda t: (1.0, -1.0) if t < 4 else (3.0, 2.0)),
            ),
            "interrupted",
        ),
        # A unit runs into its stroke end: u is not what levelling needed.
        (
            (("rest", 4, (-2.0, -6.0)), ("move", 12, (149.5, 20.0)), ("rest", 4, (0.1, 0.1))),
            "at_stroke",
        ),
        (
            (("rest", 4, (7.5, -3.0)), ("move", 3, (30.0, -60.0)), ("rest", 4, (0.1, 0.1))),
            "out_of_range",
        ),
    ],
)
def test_bad_segments_are_rejected_and_counted(segments: tuple, reason: str) -> None:
    ex = extract_pairs(*_series(*segments))
    assert ex.pairs == []
    assert _rejected(ex) == {reason: 1}


# ----------------------------------------------------------------------- t2fnn-train
@pytest.fixture(scope="module")
def small_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    bag = tmp_path_factory.mktemp("train") / "session"
    record_session(bag, SessionConfig(adjustments=14), OperatorParams(), seed=21)
    return bag


def _run(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.slow
def test_train_end_to_end_writes_every_output(
    small_bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    code, stdout, err = _run(capsys, str(small_bag), "--out", str(out), "--min-pairs", "10")
    assert code == 0, err
    assert "pairs" in stdout and err == ""
    names = {"model.json", "rmse.png", "weight_rule4.png", "pairs.csv", "summary.json"}
    names |= {f"rule_table_{z}.{ext}" for z in ("ux", "uy") for ext in ("md", "csv")}
    assert {p.name for p in out.iterdir()} == names
    for png in ("rmse.png", "weight_rule4.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    summary = json.loads((out / "summary.json").read_text())
    rows = list(csv.DictReader((out / "pairs.csv").open()))
    assert summary["pairs_used"] == len(rows) >= 10
    assert summary["pairs_used"] + summary["pairs_rejected"] == 14
    assert summary["final_rmse_mm"] < 0.2 * summary["initial_rmse_mm"]
    model = IT2FNN.load(out / "model.json")
    assert model.metadata["training"]["samples"] == len(rows)
    assert model.metadata["data"]["pairs"] == len(rows)
    # The model reproduces its own training data about as well as the summary says.
    theta = np.array([[float(r["theta_x_deg"]), float(r["theta_y_deg"])] for r in rows])
    u = np.array([[float(r["u_x_mm"]), float(r["u_y_mm"])] for r in rows])
    rmse = np.sqrt(np.sum((model.predict(theta) - u) ** 2) / len(rows))
    assert rmse == pytest.approx(summary["final_rmse_mm"], rel=1e-3)
    # the interval figures of the summary are the model's
    iv, width = summary["intervals"], model.weights_upper - model.weights_lower
    assert iv["inverted"] == iv["inverted_during_training"] == 0
    assert iv["collapsed"] == int((width <= 1e-9).sum()) and iv["of"] == 50
    assert iv["median_width_mm"] == pytest.approx(np.median(width), abs=1e-3)
    assert iv["max_width_mm"] == pytest.approx(width.max(), abs=1e-3)
    lower, upper = model.predict_interval(theta)
    assert iv["median_output_width_mm"] == pytest.approx(np.median(upper - lower), abs=1e-3)
    ends = np.array([[float(r["theta_end_x_deg"]), float(r["theta_end_y_deg"])] for r in rows])
    assert np.abs(ends).max() <= 0.5  # where each adjustment read level
    table = (out / "rule_table_ux.md").read_text()
    assert "theta_y PS" in table and table.count("\n| theta_y") == 5


@pytest.mark.slow
def test_bag_series_equal_rclpy_decoding(small_bag: Path) -> None:
    """read_bag_series (raw CDR, decoded a topic at once) gives exactly the series that rclpy's
    deserialisation of every message gives."""
    from leveling_bag.reader import BagReader

    angles, joints = read_bag_series(small_bag)
    ref: dict[str, list] = {"/rig/inclination": [], "/rig/joint_states": []}
    with BagReader(small_bag) as bag:
        for m, msg in bag.decoded(list(ref)):
            t = (m.log_time_ns - bag.start_ns) * 1e-9
            if m.topic == "/rig/inclination":
                ref[m.topic].append((t, msg.vector.x, msg.vector.y))
            else:
                k = [list(msg.name).index(j) for j in ("unit_x", "unit_y")]
                row = [msg.position[i] for i in k] + [msg.velocity[i] for i in k]
                ref[m.topic].append((t, *row))
    a, j = (np.array(ref[k]) for k in ref)
    np.testing.assert_array_equal(angles.t_s, a[:, 0])
    np.testing.assert_array_equal(angles.theta_deg, np.degrees(a[:, 1:]))
    np.testing.assert_array_equal(joints.t_s, j[:, 0])
    np.testing.assert_array_equal(np.hstack([joints.pos_m, joints.vel_m_s]), j[:, 1:])


def _write_bag(path: Path, *, angles: bool, cut_joint_message: int | None = None) -> None:
    """Five joint states (and angles, if asked); message ``cut_joint_message`` cut short."""
    from mcap_ros2._dynamic import serialize_dynamic

    from leveling_bag import schema
    from leveling_bag.topic import Topic
    from leveling_bag.writer import BagWriter

    def encoder(type_name: str):
        return serialize_dynamic(type_name, schema.message_definition(type_name))[type_name]

    joint_type, angle_type = "sensor_msgs/msg/JointState", "geometry_msgs/msg/Vector3Stamped"
    with BagWriter(path) as writer:
        writer.add_topic(Topic("/rig/joint_states", joint_type, (), schema.type_hash(joint_type)))
        if angles:
            writer.add_topic(
                Topic("/rig/inclination", angle_type, (), schema.type_hash(angle_type))
            )
        for k in range(5):
            msg = {"name": ["unit_x", "unit_y"], "position": [0.0, 0.0], "velocity": [0.0, 0.0]}
            data = encoder(joint_type)(msg)
            data = data[:30] if k == cut_joint_message else data
            writer.write("/rig/joint_states", data, k * 10**8, k * 10**8)
            if angles:
                vector = encoder(angle_type)({"vector": {"x": 0.01, "y": 0.0, "z": 0.0}})
                writer.write("/rig/inclination", vector, k * 10**8, k * 10**8)


@pytest.mark.parametrize(
    "case", ["missing", "corrupt", "no_angle_topic", "malformed_message", "too_few_pairs"]
)
def test_bad_bags_are_one_line_errors(
    case: str, small_bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag, extra = tmp_path / "bag", []
    if case == "missing":
        expected = "does not exist"
    elif case == "corrupt":
        bag = tmp_path / "broken.mcap"
        bag.write_bytes(b"\x89MCAP0\r\n" + bytes(range(256)) * 4)
        expected = "cut off"
    elif case == "no_angle_topic":
        _write_bag(bag, angles=False)
        expected = "no angle topic /rig/inclination"
    elif case == "malformed_message":
        _write_bag(bag, angles=True, cut_joint_message=3)
        expected = "/rig/joint_states, message 3: 2 joint names, beyond the message end"
    else:
        bag, extra, expected = (
            small_bag,
            ["--min-pairs", "1000"],
            "usable pairs, need at least 1000",
        )
    code, stdout, err = _run(capsys, str(bag), "--out", str(tmp_path / "out"), *extra)
    assert code == 1 and stdout == ""
    assert err.startswith("t2fnn-train: error: ") and err.count("\n") == 1
    assert expected in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


# ----------------------------------------------------------------------- the shipped model
@pytest.fixture(scope="module")
def shipped() -> IT2FNN:
    return IT2FNN.load(SHIPPED_MODEL)


def test_shipped_rule_tables_have_the_papers_sign_pattern(shipped: IT2FNN) -> None:
    """u_x ~ -K theta_y and u_y ~ -K theta_x: Tables 1 and 2 (rows theta_y, columns theta_x)."""
    mid = 0.5 * (shipped.weights_lower + shipped.weights_upper)
    ux = mid[:, 0].reshape(5, 5).T  # [theta_y set, theta_x set], as the paper's tables
    uy = mid[:, 1].reshape(5, 5).T
    for table, along in ((ux, 0), (uy, 1)):
        # Positive for negative angles (NB, NS), negative for positive ones (PS, PB).
        means = table.mean(axis=1 - along)
        assert means[0] > means[1] > 10 > abs(means[2]) and -10 > means[3] > means[4]
        # About 10 to 13 mm per degree at +-3 deg, as the paper's ~20 to 48 mm cells there.
        assert 25 < means[1] < 45 and -45 < means[3] < -25


def test_shipped_intervals_are_proper_everywhere(shipped: IT2FNN) -> None:
    """Type-2 in every consequent: no interval inverted or collapsed, widths of the data's
    scatter (a few mm), not the former drift (up to 155 mm)."""
    width = shipped.weights_upper - shipped.weights_lower
    assert np.all(width > 1.0) and width.max() < 30.0
    assert shipped.metadata["training"]["eq16"] == "printed"


@pytest.mark.slow
def test_shipped_model_levels_the_papers_start_angles(shipped: IT2FNN) -> None:
    """Its output is close to the change the rig's statics need (default CoG depth 0.2 m)."""
    from dataclasses import replace

    from cable_rig_sim.params import RigParams
    from cable_rig_sim.statics import resolve_cog_offset
    from leveling_evaluation.manual_session import level_position_m

    for theta in PAPER_START_ANGLES_DEG:
        params = replace(RigParams(), initial_tilt_deg=theta)
        true_mm = 1e3 * level_position_m(params, resolve_cog_offset(params), np.zeros(2))
        u = shipped.predict(np.array(theta))
        # The training payloads' CoG depths spread the gain over 9 to 13 mm/deg.
        assert np.all(np.abs(u - true_mm) <= 0.15 * np.abs(true_mm) + 3.0), (theta, u, true_mm)


@pytest.mark.slow
@pytest.mark.skipif(not SHIPPED_BAG.is_dir(), reason="the shipped bag is not in this checkout")
def test_shipped_model_is_what_the_shipped_bag_trains(
    shipped: IT2FNN, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, _, err = _run(capsys, str(SHIPPED_BAG), "--out", str(tmp_path))
    assert code == 0, err
    again = IT2FNN.load(tmp_path / "model.json")
    np.testing.assert_allclose(again.weights_lower, shipped.weights_lower, atol=1e-9)
    np.testing.assert_allclose(again.weights_upper, shipped.weights_upper, atol=1e-9)
    assert json.loads((tmp_path / "summary.json").read_text())["pairs_used"] >= 492
