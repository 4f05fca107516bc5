"""The shipped Foxglove layout: well formed, and every topic it shows is one the stack publishes."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

from leveling_common import interface as wire

LAYOUT = Path(__file__).parents[2] / "leveling_bringup" / "config" / "foxglove_layout.json"
PUBLISHED = {
    wire.resolve(name)
    for name in (
        wire.IMU,
        wire.TRUE_INCLINATION,
        wire.JOINT_STATES,
        wire.POSITION_COMMANDS,
        wire.INCLINATION,
        wire.OUTPUT,
        wire.SCENE,
        wire.BODY_TRANSFORM,
        wire.DIAGNOSTICS,
    )
}


def _leaves(node: Any) -> list[str]:
    if isinstance(node, str):
        return [node]
    assert set(node) >= {"direction", "first", "second"}, node
    assert node["direction"] in ("row", "column") and 0 < node.get("splitPercentage", 50) < 100
    return _leaves(node["first"]) + _leaves(node["second"])


def test_every_panel_in_the_layout_has_a_config_and_every_config_a_place() -> None:
    layout = json.loads(LAYOUT.read_text())
    panels = _leaves(layout["layout"])
    assert sorted(panels) == sorted(layout["configById"])
    assert len(panels) == len(set(panels))
    kinds = {p.split("!")[0] for p in panels}
    assert {"3D", "Plot", "DiagnosticSummary"} <= kinds


def test_every_topic_the_layout_shows_is_published_by_the_stack() -> None:
    config = json.loads(LAYOUT.read_text())["configById"]
    shown = set(config["3D!rig"]["topics"])
    assert config["3D!rig"]["followTf"] == "world"  # the frame of every marker
    for panel, settings in config.items():
        for path in settings.get("paths", []):
            topic, field = re.fullmatch(r"(/[\w/]+)\.(.+)", path["value"]).groups()  # type: ignore[union-attr]
            shown.add(topic)
            assert re.fullmatch(r"[a-z_]+(\.[a-z_]+|\[\d\])*", field), (panel, field)
    shown.add(config["DiagnosticSummary!diagnostics"]["topicToRender"])
    assert shown <= PUBLISHED, shown - PUBLISHED
    # The interval on leveling/output: its six fields, each at the index the labels give.
    output = [p["value"] for p in config["Plot!output"]["paths"]]
    for label in ("u_x_m", "u_x_lower_m", "u_x_upper_m", "u_y_m", "u_y_lower_m", "u_y_upper_m"):
        assert f"/leveling/output.data[{wire.OUTPUT_LABELS.index(label)}]" in output
