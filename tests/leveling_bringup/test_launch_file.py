"""The launch-file interpreter: arguments, conditions, namespaces, parameters, one-line errors.

Small launch files written here pin each rule; the shipped leveling.launch.xml is read with
its defaults and with a namespace, as the demo reads it.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from leveling_bringup import ament
from leveling_bringup.launch_file import LaunchFileError, load

REPO = Path(__file__).resolve().parents[2]
SHIPPED = REPO / "leveling_bringup" / "launch" / "leveling.launch.xml"


def share(package: str) -> Path:
    """find-pkg-share from the source tree: <repo>/<package> holds launch/ and config/."""
    if package not in ament.PACKAGES:
        raise LookupError(f"package '{package}' not found")
    return REPO / package


def write(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "t.launch.xml"
    path.write_text(f'<?xml version="1.0"?>\n<launch>\n{body}\n</launch>\n')
    return path


def ros_args(process: object) -> list[str]:
    args = list(process.arguments)  # type: ignore[attr-defined]
    return args[args.index("--ros-args") :]


def test_argument_defaults_and_overrides_reach_the_node(tmp_path: Path) -> None:
    path = write(
        tmp_path,
        '<arg name="mass" default="50.0"/><arg name="net" default="t2fnn"/>'
        '<let name="tilt" value="[$(var mass), 1.5]"/>'
        '<node pkg="p" exec="e" name="n"><param name="m" value="$(var mass)"/>'
        '<param name="t" value="$(var tilt)"/><param name="k" value="$(var net)" type="str"/>'
        "</node>",
    )
    (default,) = load(path, share=share).processes
    assert ros_args(default) == ["--ros-args", "-r", "__node:=n", "-p", "m:=50.0",
                                 "-p", "t:=[50.0, 1.5]", "-p", "k:='t2fnn'"]  # fmt: skip
    (given,) = load(path, {"mass": "60", "net": "it's"}, share=share).processes
    assert ros_args(given)[3:] == ["-p", "m:=60", "-p", "t:=[60, 1.5]", "-p", "k:='it''s'"]


def test_typed_parameters_are_converted_or_refused_on_their_line(tmp_path: Path) -> None:
    path = write(
        tmp_path,
        '<arg name="v" default="7"/>\n<node pkg="p" exec="e">\n'
        '<param name="f" value="$(var v)" type="float"/>\n'
        '<param name="i" value="$(var v)" type="int"/>\n'
        '<param name="b" value="True" type="bool"/>\n</node>',
    )
    (process,) = load(path, share=share).processes
    assert ros_args(process)[3:] == ["-p", "f:=7.0", "-p", "i:=7", "-p", "b:=true"]
    with pytest.raises(LaunchFileError, match=rf"^{path}:5: param f: 'x' is not a float$"):
        load(path, {"v": "x"}, share=share)


def test_if_and_unless_select_actions(tmp_path: Path) -> None:
    path = write(
        tmp_path,
        '<arg name="on" default="false"/>'
        '<node pkg="p" exec="a" if="$(var on)"/><node pkg="p" exec="b" unless="$(var on)"/>'
        '<group if="$(var on)"><node pkg="p" exec="c"/></group>',
    )
    assert [p.executable for p in load(path, share=share).processes] == ["b"]
    assert [p.executable for p in load(path, {"on": "1"}, share=share).processes] == ["a", "c"]
    with pytest.raises(LaunchFileError, match=r":3: if='yes': expected true/false/1/0"):
        load(path, {"on": "yes"}, share=share)


def test_namespaces_push_join_and_end_with_their_group(tmp_path: Path) -> None:
    path = write(
        tmp_path,
        '<arg name="ns" default=""/>'
        '<group><push_ros_namespace namespace="$(var ns)"/>'
        '<node pkg="p" exec="a"/><node pkg="p" exec="b" namespace="sub"/>'
        '<node pkg="p" exec="c" namespace="/abs"/></group>'
        '<node pkg="p" exec="d"/>',
    )
    root = load(path, share=share).processes
    assert [p.fqn for p in root] == ["/a", "/sub/b", "/abs/c", "/d"]
    assert "-r" in ros_args(root[1]) and "__ns:=/sub" in ros_args(root[1])
    assert not any(a.startswith("__ns:=") for a in ros_args(root[0]))
    cell = load(path, {"ns": "/cellA"}, share=share).processes
    assert [p.fqn for p in cell] == ["/cellA/a", "/cellA/sub/b", "/abs/c", "/d"]
    assert [p.namespace for p in cell] == ["/cellA", "/cellA/sub", "/abs", ""]
    with pytest.raises(LaunchFileError, match=r"invalid ROS namespace '/9x'"):
        load(path, {"ns": "9x"}, share=share)


def test_params_from_yaml_come_first_and_remaps_last(tmp_path: Path) -> None:
    (tmp_path / "n.yaml").write_text("/**:\n  ros__parameters:\n    a: 1\n")
    path = write(
        tmp_path,
        f'<node pkg="p" exec="e"><param from="{tmp_path}/n.yaml"/>'
        '<param name="a" value="2"/><remap from="/clock" to="clock"/></node>',
    )
    (process,) = load(path, share=share).processes
    assert ros_args(process)[3:] == ["--params-file", f"{tmp_path}/n.yaml", "-p", "a:=2",
                                     "-r", "/clock:=clock"]  # fmt: skip
    missing = write(tmp_path, '<node pkg="p" exec="e">\n<param from="/no/such.yaml"/></node>')
    with pytest.raises(LaunchFileError, match=r":4: no parameter file /no/such.yaml$"):
        load(missing, share=share)


def test_args_split_at_spaces_but_never_inside_a_substituted_value(tmp_path: Path) -> None:
    path = write(
        tmp_path,
        '<arg name="out" default="my bags/run 1"/>'
        '<node pkg="p" exec="e" args="-o $(var out) --tag x$(var out)y  --flag"/>',
    )
    (process,) = load(path, share=share).processes
    args = list(process.arguments)
    assert args[: args.index("--ros-args")] == [
        "-o", "my bags/run 1", "--tag", "xmy bags/run 1y", "--flag"]  # fmt: skip


@pytest.mark.parametrize(
    ("body", "line", "message"),
    [
        ('<arg name="a" default="1"/>\n<include file="x"/>', 4, "unsupported tag <include>"),
        ('<arg name="a"/>', 3, "argument 'a' has no default: pass a:=<value>"),
        ('<node pkg="p" exec="e" nmae="x"/>', 3, "<node> does not take attribute 'nmae'"),
        ('<node pkg="p" exec="e">\n<env name="A" value="1"/></node>', 4, "unsupported tag <env>"),
        ('<node pkg="p" exec="e" name="$(var nope)"/>', 3, r"\$\(var nope\): no such argument"),
        ('<node pkg="p" exec="$(env HOME)"/>', 3, "unsupported substitution"),
        ('<node pkg="p" exec="e" name="$(find-pkg-share nope)"/>', 3, "package 'nope' not found"),
        ('<node pkg="p"/>', 3, "<node> needs attribute 'exec'"),
        ("<node pkg='p' exec='e'>", 4, "not well-formed XML"),
    ],
)
def test_an_unsupported_or_broken_file_gives_one_line_naming_file_and_line(
    tmp_path: Path, body: str, line: int, message: str
) -> None:
    path = write(tmp_path, body)
    with pytest.raises(LaunchFileError, match=rf"^{path}:{line}: .*{message}") as error:
        load(path, share=share)
    assert "\n" not in str(error.value)


def test_an_undeclared_argument_is_refused(tmp_path: Path) -> None:
    path = write(tmp_path, '<arg name="mass" default="1"/>')
    with pytest.raises(LaunchFileError, match=rf"^{path}: no such argument mas \(declared: mass\)"):
        load(path, {"mas": "2"}, share=share)


def test_the_shipped_launch_file_starts_rig_sensor_controller_and_optionally_a_recorder() -> None:
    plan = load(SHIPPED, share=share)
    assert [(p.package, p.executable, p.fqn) for p in plan.processes] == [
        ("cable_rig_sim", "cable_rig_sim", "/cable_rig_sim"),
        ("angle_sensor_sim", "angle_sensor_sim", "/angle_sensor_sim"),
        ("leveling_controller", "leveling_controller", "/leveling_controller"),
    ]
    rig = ros_args(plan.processes[0])
    assert rig[rig.index("--params-file") + 1] == str(
        REPO / "cable_rig_sim/config/cable_rig_sim.yaml"
    )
    for expected in ("initial_tilt_deg:=[5.8, 2.7]", "cog_offset_m:=[0.0, 0.0, -0.2]",
                     "payload_mass_kg:=50.0", "/clock:=/clock"):  # fmt: skip
        assert expected in rig
    recorded = load(
        SHIPPED,
        {"namespace": "/cellB", "record": "true", "bag_path": "/tmp/b", "clock": "clock",
         "tilt_x_deg": "-5.6", "payload_mass_kg": "60"},
        share=share,
    ).processes  # fmt: skip
    assert [p.fqn for p in recorded] == ["/cellB/cable_rig_sim", "/cellB/angle_sensor_sim",
                                         "/cellB/leveling_controller", "/cellB/bag_recorder"]  # fmt: skip
    assert "initial_tilt_deg:=[-5.6, 2.7]" in ros_args(recorded[0])
    assert "payload_mass_kg:=60.0" in ros_args(recorded[0])
    recorder = list(recorded[3].arguments)
    assert recorder[:4] == ["-o", "/tmp/b", "--regex", plan_regex("/cellB")]


def plan_regex(namespace: str) -> str:
    """The recorder's topic selection, read back through the interpreter."""
    import re

    regex = load(SHIPPED, {"namespace": namespace}, share=share).variables["record_regex"]
    own = [f"{namespace}/rig/imu", f"{namespace}/leveling/output", f"{namespace}/clock",
           "/diagnostics"]  # fmt: skip
    other = ["/cellX/rig/imu", "/rosout", "/parameter_events", f"{namespace}/rigs"]
    assert all(re.search(regex, t) for t in own) and not any(re.search(regex, t) for t in other)
    return regex


REAL_RIG = REPO / "leveling_controller" / "launch" / "real_rig.launch.xml"


def test_the_real_rig_launch_file_starts_the_controller_alone_wired_for_ros2_control() -> None:
    plan = load(REAL_RIG, {"input": "imu", "imu_topic": "/imu/data_raw"}, share=share)
    assert [(p.package, p.executable, p.fqn) for p in plan.processes] == [
        ("leveling_controller", "leveling_controller", "/leveling_controller")
    ]
    args = ros_args(plan.processes[0])
    files = [args[i + 1] for i, a in enumerate(args) if a == "--params-file"]
    config = REPO / "leveling_controller" / "config"
    assert files == [str(config / "leveling_controller.yaml"), str(config / "real_rig.yaml")]
    for expected in ("input:='imu'", "autostart:=false", "enabled:=true", "rig/imu:=/imu/data_raw",
                     "rig/position_commands:=/forward_position_controller/commands",
                     "rig/joint_states:=/joint_states"):  # fmt: skip
        assert expected in args


@pytest.mark.slow  # a process
def test_the_real_rig_controller_starts_unconfigured_and_stops_cleanly_in_that_state() -> None:
    import signal
    import subprocess
    import sys
    import time

    plan = load(REAL_RIG, {"input": "imu"}, share=share)
    cmd = [sys.executable, "-m", "leveling_controller.main", *ros_args(plan.processes[0])]
    env = {
        **__import__("os").environ,
        "ROS_DOMAIN_ID": "173",
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
    }
    proc = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env
    )
    try:
        time.sleep(4.0)
    finally:
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=20)
    assert proc.returncode == 0, out
    assert "angles from the IMU on /imu/data" not in out  # managed: not configured yet
    assert "stopping: 0 samples" in out
    assert "stopping:" in out and "Traceback" not in out
