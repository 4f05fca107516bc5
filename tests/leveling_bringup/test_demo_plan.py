"""What the demo starts, read from the launch file without starting it: one set per rig."""

from __future__ import annotations

from pathlib import Path

import pytest

from leveling_bringup import demo


def rigs(tmp_path: Path, *argv: str) -> list[demo.Rig]:
    return demo.make_rigs(demo.parser().parse_args(list(argv)), tmp_path)


def test_one_rig_runs_in_the_root_namespace_on_the_global_clock(tmp_path: Path) -> None:
    (rig,) = rigs(tmp_path, "--tilt", "1.5", "-2", "--rtf", "3")
    assert [c.name for c in rig.children] == ["rig", "sensor", "controller"]
    argv = rig.children[0].argv
    assert Path(argv[0]).name == "cable_rig_sim" and "__ns:=" not in " ".join(argv)
    assert {"initial_tilt_deg:=[1.5, -2.0]", "real_time_factor:=3.0", "/clock:=/clock"} <= set(argv)
    assert "enabled:=false" in rig.children[2].argv
    assert rig.controller_fqn() == "/leveling_controller"


def test_two_rigs_get_their_namespace_clock_tilt_and_logs(tmp_path: Path) -> None:
    a, b = rigs(tmp_path, "--rigs", "2", "--launch-arg", "payload_mass_kg:=60")
    assert (a.namespace, b.namespace) == ("/cellA", "/cellB")
    assert (a.tilt_deg, b.tilt_deg) == ((5.8, 2.7), (-5.6, -2.6))
    for rig in (a, b):
        for child in rig.children:
            assert f"__ns:={rig.namespace}" in child.argv
            assert child.log_path.name.startswith(f"{rig.label}_")
        assert "/clock:=clock" in rig.children[0].argv
        assert "payload_mass_kg:=60.0" in rig.children[0].argv
    assert "initial_tilt_deg:=[-5.6, -2.6]" in b.children[0].argv
    assert b.controller_fqn() == "/cellB/leveling_controller"


@pytest.mark.parametrize(
    ("arg", "message"),
    [("namespace:=/x", "set by the demo"), ("mass", "expected NAME:=VALUE"),
     ("mass:=1", "no such argument mass")],
)  # fmt: skip
def test_a_bad_launch_argument_is_refused_with_one_line(
    tmp_path: Path, arg: str, message: str
) -> None:
    with pytest.raises(ValueError, match=message) as error:
        rigs(tmp_path, "--launch-arg", arg)
    assert "\n" not in str(error.value)


def test_controller_status_is_matched_by_its_fully_qualified_name() -> None:
    from leveling_controller.node import STATUS_NAME

    assert demo.is_controller_status(
        "/cellA/leveling_controller: leveling", "/cellA/leveling_controller"
    )
    assert not demo.is_controller_status(
        "/cellA/leveling_controller: leveling", "/leveling_controller"
    )
    assert not demo.is_controller_status(
        "/cellAB/leveling_controller: x", "/cellA/leveling_controller"
    )
    assert demo.is_controller_status(STATUS_NAME, "/leveling_controller")
    assert not demo.is_controller_status(STATUS_NAME, "/cellA/leveling_controller")
