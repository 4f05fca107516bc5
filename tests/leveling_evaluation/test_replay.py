"""Offline replay: a run recorded from the three nodes in lockstep, replayed with the policy.

One real run (rig, sensor and controller on sim time, the bag Recorder in the same
executor) is recorded once for the module; every test replays that bag or a damaged copy.
"""

from __future__ import annotations

import csv
import dataclasses
import random
import shutil
from collections.abc import Iterator
from pathlib import Path

import pytest

from leveling_bag.reader import BagReader
from leveling_bag.writer import BagWriter
from leveling_controller.policy import load_inverse_model
from leveling_evaluation.replay import (
    ReplayError,
    ReplayOptions,
    ReplayResult,
    read_events,
    replay_bag,
    replay_events,
)
from leveling_evaluation.replay_cli import CSV_NAME, PNG_NAME, main

TOPICS = (
    "/clock",
    "/rig/inclination",
    "/rig/joint_states",
    "/rig/position_commands",
    "/leveling/output",
    "/diagnostics",
)
RUN_S = 6.0  # from (3, -2) deg: HOLD, LEVELING and LEVEL (level after about 4.5 s)
# The replay performs the node's float operations on the node's inputs in the node's order,
# so the results are bit-identical; 1e-9 mm (a picometre) only allows for a library that
# sums in another order, far below anything physical (the units' resolution is ~1e-3 mm).
EXACT_MM = 1e-9


@pytest.fixture(scope="module")
def recorded_bag(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """A bag of one closed-loop run with the default model (module-wide: recorded once)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node

    from tests.integration.harness import Loop

    path = tmp_path_factory.mktemp("replay") / "run"
    context = Context()  # as the ros_context fixture, but shared by the module's tests
    rclpy.init(context=context, domain_id=random.randint(1, 101))
    try:
        loop = Loop(context, initial_tilt_deg=(3.0, -2.0))
        node = Node("recorder", context=context)
        loop.executor.add_node(node)
        try:
            from leveling_bag.record import Recorder

            with BagWriter(path) as writer:
                recorder = Recorder(node, writer, topics=TOPICS)

                def subscribed() -> bool:
                    recorder.poll_topics()
                    return len(recorder.recorded_topics) == len(TOPICS)

                loop.spin_until(subscribed)

                def recorded() -> list[tuple[int, int]]:  # (sent, in the bag) per topic
                    counts, ctl = writer.counts, loop.controller._published
                    sent = {
                        "/clock": loop.rig._steps,
                        "/rig/joint_states": loop.rig._steps,
                        "/rig/inclination": loop.sensor._published,
                        "/rig/position_commands": ctl["commands"],
                        "/leveling/output": ctl["outputs"],
                    }
                    return [(n, counts.get(topic, 0)) for topic, n in sent.items()]

                loop.advance(RUN_S, delivered=recorded)
                for _ in range(20):  # deliver the last step's messages to the recorder
                    loop.executor.spin_once(timeout_sec=0.0)
                recorder.destroy()
            assert loop.state() == "LEVEL"
        finally:
            loop.close()
            node.destroy_node()
    finally:
        context.try_shutdown()
    yield path


@pytest.fixture(scope="module")
def same_model(recorded_bag: Path) -> ReplayResult:
    return replay_bag(recorded_bag, load_inverse_model("", "t2fnn"))


def test_the_recorded_model_reproduces_commands_outputs_and_states(
    same_model: ReplayResult,
) -> None:
    s = same_model.summary
    assert (s.clock, s.joint_tie) == ("sim", "before")
    assert s.ticks >= round(RUN_S * 50)  # the timer's, and the samples' off its grid
    assert s.recorded_commands >= 50 and s.recorded_outputs >= 50
    assert s.replay_commands == s.recorded_commands == s.matched_commands
    assert s.replay_outputs == s.recorded_outputs == s.matched_outputs
    assert s.timing_mismatches == 0 and s.unmatched_recorded == 0
    assert s.max_command_diff_mm <= EXACT_MM
    assert s.max_output_diff_mm <= EXACT_MM
    assert s.states_compared >= 5 and s.state_agreement == 1.0
    assert s.decisions == len(same_model.records)


def test_the_run_covers_hold_leveling_and_level(recorded_bag: Path) -> None:
    events = read_events(recorded_bag)
    assert [e.value for e in events if e.kind == "diag"][:2] == ["HOLD", "LEVELING"]
    assert {e.value for e in events if e.kind == "diag"} == {"HOLD", "LEVELING", "LEVEL"}


def test_the_joint_tie_cannot_move_a_decision_made_on_its_sample(recorded_bag: Path) -> None:
    """Here each sample is made from the rig's IMU message of a step, so the node takes it
    after that step's joint state; its own step then uses that position whichever side of
    the timer's tick at the same time the joint state went (the tie matters where a sample
    comes first). Forced the other way, the replay still reproduces every decision."""
    model = load_inverse_model("", "t2fnn")
    s = replay_bag(recorded_bag, model, ReplayOptions(joint_tie="after")).summary
    assert s.joint_tie == "after"
    assert s.matched_commands == s.recorded_commands >= 50
    assert s.timing_mismatches == 0 and s.max_command_diff_mm <= EXACT_MM


def test_the_decisions_follow_the_samples_not_the_timer_rate(recorded_bag: Path) -> None:
    """The node decides on each sample as it arrives; its timer only stops the units on
    stale samples (none in this run) and paces the diagnostics. So a wrong rate_hz (40
    instead of 50 Hz: a 25 ms rate limit, still below the 50 ms between samples) replays
    every decision the same."""
    model = load_inverse_model("", "t2fnn")
    s = replay_bag(recorded_bag, model, ReplayOptions(rate_hz=40.0)).summary
    assert s.matched_commands == s.recorded_commands >= 50
    assert s.timing_mismatches == 0 and s.max_command_diff_mm <= EXACT_MM


def test_the_t1fnn_replay_shows_its_differences(recorded_bag: Path) -> None:
    s = replay_bag(recorded_bag, load_inverse_model("", "t1fnn")).summary
    assert s.matched_outputs > 50
    # T1's interval is a point, T2's is wide: the interval ends differ by millimetres.
    assert s.max_output_diff_mm > 1.0
    assert 1e-3 < s.max_command_diff_mm < 5.0  # same inputs: small but real command changes


def test_a_jump_in_log_time_is_refused_rather_than_ticked_through(recorded_bag: Path) -> None:
    events = read_events(recorded_bag)
    model = load_inverse_model("", "t2fnn")
    late = dataclasses.replace(events[-1], log_ns=events[-1].log_ns + 2 * 3600 * 10**9)
    with pytest.raises(ReplayError, match=r"log time jumps by 7200\.0 s"):
        replay_events([*events[:-1], late], model)
    # The same run without the jump replays, and so does the jump under a raised limit.
    assert replay_events(events, model).summary.matched_commands > 0
    ok = replay_events([*events[:-1], late], model, ReplayOptions(max_gap_s=7300.0))
    assert ok.summary.matched_commands > 0


def test_cli_prints_the_summary_and_writes_csv_and_png(
    recorded_bag: Path, same_model: ReplayResult, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    out = tmp_path / "out"
    assert main([str(recorded_bag), "--network", "t1fnn", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "t1fnn" in text and "max |difference|" in text and "recorded states agree" in text
    with (out / CSV_NAME).open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == same_model.summary.decisions
    assert any(float(r["output_diff_mm"] or 0) > 1.0 for r in rows)
    assert (out / PNG_NAME).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def _copy_without(bag: Path, target: Path, dropped: set[str]) -> Path:
    with BagReader(bag) as reader, BagWriter(target) as writer:
        for name, topic in reader.topics.items():
            if name not in dropped:
                writer.add_topic(topic)
        keep = [t for t in reader.topics if t not in dropped]
        for m in reader.messages(keep):
            writer.write(m.topic, m.data, m.log_time_ns, m.publish_time_ns)
    return target


def _truncated(bag: Path, target: Path) -> Path:
    shutil.copytree(bag, target)
    mcap = next(target.glob("*.mcap"))
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) // 2])
    return target


@pytest.mark.parametrize(
    ("make", "expected"),
    [
        (
            lambda bag, tmp: _copy_without(bag, tmp / "nojoints", {"/rig/joint_states"}),
            "no /rig/joint_states",
        ),
        (
            lambda bag, tmp: _copy_without(
                bag, tmp / "noout", {"/rig/position_commands", "/leveling/output"}
            ),
            "no /rig/position_commands or /leveling/output",
        ),
        (lambda bag, tmp: _truncated(bag, tmp / "cut"), "cut off"),
        (lambda bag, tmp: tmp / "missing", "does not exist"),
    ],
    ids=["missing-topic", "no-controller-output", "truncated", "missing-path"],
)
def test_bad_bags_give_one_line_and_exit_1(
    recorded_bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture, make: object, expected: str
) -> None:
    path = make(recorded_bag, tmp_path)  # type: ignore[operator]
    assert main([str(path)]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("leveling-replay: error:") and expected in err
    assert "\n" not in err and "Traceback" not in err


def test_without_clock_the_joint_state_stamps_give_the_sim_clock(
    recorded_bag: Path, same_model: ReplayResult, tmp_path: Path
) -> None:
    bag = _copy_without(recorded_bag, tmp_path / "noclock", {"/clock"})
    s = replay_bag(bag, load_inverse_model("", "t2fnn")).summary
    assert s.clock == "sim"
    assert s == same_model.summary
    wall = replay_bag(bag, load_inverse_model("", "t2fnn"), ReplayOptions(clock="wall")).summary
    assert wall.unmatched_recorded > 0  # the wall clock is the wrong one for this run


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["--model", "nope.json"], "nope.json"),
        (["--set", "step_fraction=2"], "step_fraction"),
        (["--set", "gain=1"], "expected NAME=VALUE"),
    ],
)
def test_bad_model_or_option_gives_one_line_and_exit_1(
    recorded_bag: Path, capsys: pytest.CaptureFixture, args: list[str], expected: str
) -> None:
    assert main([str(recorded_bag), *args]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("leveling-replay: error:") and expected in err and "\n" not in err
