"""The demo supervisor end to end: three processes, a levelled payload, a plot, clean stops."""

from __future__ import annotations

import argparse
import math
import random
import signal
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pytest

from leveling_bringup import demo as demo_module
from leveling_bringup.demo import Child, Rig


def demo(tmp_path: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "leveling_bringup.demo", "--output-dir", str(tmp_path),
         "--bag-dir", str(tmp_path / "bags"), *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )  # fmt: skip


@pytest.mark.slow  # the demo supervisor and its processes
def test_demo_levels_records_plots_and_stops_every_process(tmp_path: Path) -> None:
    proc = demo(tmp_path, "--duration", "10", "--rtf", "2")
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode == 0, out
    assert "settling time" in out and "stopped controller, sensor, rig cleanly" in out
    report = next(line for line in out.splitlines() if line.startswith("settling time"))
    settle = float(report.split("true ")[1].split(" s")[0])
    assert settle < 10.0
    plots = [
        p for p in tmp_path.glob("leveling_*") if not p.name.endswith(("_rig.png", "_scene.png"))
    ]
    assert [p.suffix for p in plots] == [".png"] and plots[0].stat().st_size > 10_000
    # Beside the plot, the rendered rig; or, with no GL context, one line that says so.
    line = next(line for line in out.splitlines() if line.startswith("picture: "))
    if "no GL context" in line:
        assert not list(tmp_path.glob("leveling_*_rig.png"))
    else:
        rig_png = plots[0].with_name(plots[0].stem + "_rig.png")
        assert line == f"picture: {rig_png}" and rig_png.stat().st_size > 10_000
    # The 3-D snapshot, drawn from rig/scene, beside the plot.
    scene_png = plots[0].with_name(plots[0].stem + "_scene.png")
    assert f"scene: {scene_png}" in out and scene_png.stat().st_size > 10_000
    bags = list((tmp_path / "bags").glob("demo_*/metadata.yaml"))
    assert len(bags) == 1
    assert "Traceback" not in out
    # the bag opens in the independent reader with every topic of the run, /clock included
    from rosbags.highlevel import AnyReader

    with AnyReader([bags[0].parent]) as reader:
        counts: dict[str, int] = {}
        scenes, transforms = [], []
        for connection, _, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
            if connection.topic == "/rig/scene":
                scenes.append(msg)
            elif connection.topic == "/rig/transform":
                transforms.append(msg)
    expected = {"/rig/imu", "/rig/inclination", "/rig/true_inclination", "/rig/joint_states",
                "/rig/position_commands", "/leveling/output", "/diagnostics", "/clock",
                "/rig/scene", "/rig/transform"}  # fmt: skip
    assert expected <= set(counts) and min(counts[t] for t in expected) > 0, counts
    # The scene decodes in the independent reader: every marker in "world", four legs, and
    # the table's normal leaning by the start tilt first and upright at the end.
    assert {m.header.frame_id for s in scenes for m in s.markers} == {"world"}
    assert {(t.header.frame_id, t.child_frame_id) for t in transforms} == {("world", "payload")}

    def lean_deg(scene: Any) -> float:
        arrow = next(m for m in scene.markers if m.ns == "normal")
        a, b = ([p.x, p.y, p.z] for p in arrow.points)
        d = [q - p for p, q in zip(a, b, strict=True)]
        return math.degrees(math.acos(d[2] / math.hypot(*d)))

    assert all(sum(m.ns == "legs" for m in s.markers) == 4 for s in scenes)
    assert lean_deg(scenes[0]) > 5.0 and lean_deg(scenes[-1]) < 0.3


@pytest.mark.slow
def test_ctrl_c_stops_the_demo_and_its_children_cleanly(tmp_path: Path) -> None:
    proc = demo(tmp_path, "--no-bag")
    assert proc.stdout is not None
    for line in proc.stdout:
        if "controller enabled" in line:
            break
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert "interrupted" in out and "stopped controller, sensor, rig cleanly" in out


# The supervisor's failure paths, in this process with stand-in rigs (fast).


def _sleeper(tmp_path: Path, name: str) -> Child:
    return Child(name, [sys.executable, "-c", "import time; time.sleep(60)"], tmp_path / name)


def _rig(children: list[Child]) -> Rig:
    controller = SimpleNamespace(name="leveling_controller", fqn="/leveling_controller")
    plan = SimpleNamespace(processes=[controller], variables={"record_regex": ".*"})
    return Rig("", (0.0, 0.0), plan, children)  # type: ignore[arg-type]


@pytest.fixture
def quiet_supervisor(monkeypatch: pytest.MonkeyPatch) -> None:
    """The supervisor's env and signal handlers are restored after the test."""
    monkeypatch.setenv("ROS_DOMAIN_ID", str(random.randint(1, 101)))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "OFF")
    monkeypatch.setattr(demo_module, "_Stop", lambda: SimpleNamespace(requested=False))


def test_a_child_that_cannot_start_stops_those_already_started(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: Any, quiet_supervisor: None
) -> None:
    started = [_sleeper(tmp_path, "rig"), _sleeper(tmp_path, "sensor")]
    broken = Child("controller", [str(tmp_path / "no_such_program")], tmp_path / "controller")
    monkeypatch.setattr(demo_module, "make_rigs", lambda *_: [_rig([*started, broken])])
    try:
        code = demo_module.main(["--output-dir", str(tmp_path), "--no-bag"])
    finally:
        alive = [c.name for c in started if c.proc and c.proc.poll() is None]
        for c in started:
            if c.proc and c.proc.poll() is None:
                c.proc.kill()
                c.proc.wait()
    assert alive == []
    assert code == 1
    err = capsys.readouterr().err
    assert "cannot start controller" in err and "no_such_program" in err


def test_an_enable_service_that_never_answers_aborts_in_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: Any, quiet_supervisor: None
) -> None:
    from std_srvs.srv import SetBool

    servers = []  # a service nobody spins: discovered, never answers

    def observer(context: Any, rig: Rig) -> Any:
        import rclpy

        mute = rclpy.create_node("mute_controller", context=context)
        mute.create_service(SetBool, "leveling_controller/enable", lambda req, res: res)
        servers.append(mute)
        return real_observer(context, rig)

    real_observer = demo_module._observer
    monkeypatch.setattr(demo_module, "_observer", observer)
    monkeypatch.setattr(demo_module, "_connected", lambda series: True)
    monkeypatch.setattr(demo_module, "SERVICE_TIMEOUT_S", 0.5)
    args = argparse.Namespace(no_bag=True, duration=1.0)
    stop = SimpleNamespace(requested=False)
    code = demo_module._supervise(args, [_rig([])], stop, "x")  # type: ignore[arg-type]
    out = capsys.readouterr().out
    assert code == 1 and "demo: leveling_controller/enable did not answer within 0.5 s\n" in out


def test_a_recorder_that_fails_to_start_still_closes_its_bag(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, quiet_supervisor: None
) -> None:
    from leveling_bag import record

    def broken_recorder(*_: Any, **__: Any) -> None:
        raise RuntimeError("recorder cannot start")

    monkeypatch.setattr(record, "Recorder", broken_recorder)
    args = argparse.Namespace(no_bag=False, bag_dir=tmp_path, duration=1.0)
    stop = SimpleNamespace(requested=False)
    with pytest.raises(RuntimeError, match="recorder cannot start"):
        demo_module._supervise(args, [_rig([])], stop, "x")  # type: ignore[arg-type]
    assert (tmp_path / "demo_x" / "metadata.yaml").exists()


def test_the_run_starts_only_once_the_observer_hears_the_rig() -> None:
    # A controller that hears its sensor and rig is not enough: t = 0 of the run is the
    # observer's latest sim time, which is 0 until it has heard the rig itself.
    series = demo_module.Series()
    series.controller_values = {"samples_received": "3", "joint_states_received": "5"}
    assert not demo_module._connected(series)
    series.true.append((6.1, 5.8, 2.7))
    assert demo_module._connected(series) and series.now_s == 6.1
    series.controller_values = {"samples_received": "3", "joint_states_received": "0"}
    assert not demo_module._connected(series)
