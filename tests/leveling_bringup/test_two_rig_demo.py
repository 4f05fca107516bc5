"""``leveling-demo --rigs 2``: two namespaced rigs level side by side in one domain, apart.

Both node sets come from leveling.launch.xml (namespaces /cellA and /cellB, the paper's
first two start tilts, one simulated clock each). Each must settle, each bag must hold
only its own namespace's topics (and /diagnostics) with that rig's own start tilt, and the
demo's graph check must find no topic of a set outside its namespace.

Needs relative topic and service names in the three nodes (issue 11 item 1): before
those, the sets share /rig/* and the demo reports cross-talk (or does not connect).
"""

from __future__ import annotations

import math
import re
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # six node processes and two bags

STARTS_DEG = {"/cellA": (5.8, 2.7), "/cellB": (-5.6, -2.6)}


def first_and_last(bag: Path, topic: str) -> tuple[tuple[float, ...], tuple[float, ...]]:
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        values = [
            reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(connections=conns)
        ]
    assert values, f"{bag}: no {topic}"

    def row(m: object) -> tuple[float, ...]:
        if hasattr(m, "vector"):
            return (math.degrees(m.vector.x), math.degrees(m.vector.y))
        return tuple(1e3 * p for p in m.position[:2])  # type: ignore[attr-defined]

    return row(values[0]), row(values[-1])


def test_two_rigs_level_side_by_side_without_cross_talk(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "leveling_bringup.demo", "--rigs", "2",
         "--duration", "12", "--rtf", "2", "--output-dir", str(tmp_path),
         "--bag-dir", str(tmp_path / "bags")],
        capture_output=True, text=True, timeout=240,
    )  # fmt: skip
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out
    assert "Traceback" not in out and "no cross-talk" in out
    units_final = {}
    for ns, start in STARTS_DEG.items():
        report = re.search(rf"^{ns}: settling time .*: true ([0-9.]+) s", out, re.MULTILINE)
        assert report and float(report.group(1)) < 12.0, out
        assert f"demo: {ns}: stopped controller, sensor, rig cleanly" in out
        assert len(list(tmp_path.glob(f"leveling_*_{ns[1:]}.png"))) == 1
        (bag,) = (tmp_path / "bags").glob(f"demo_*_{ns[1:]}")
        from rosbags.highlevel import AnyReader

        with AnyReader([bag]) as reader:
            topics = {c.topic for c in reader.connections}
        assert all(t.startswith(f"{ns}/") or t == "/diagnostics" for t in topics), topics
        assert {f"{ns}/rig/position_commands", f"{ns}/rig/true_inclination", f"{ns}/clock",
                f"{ns}/leveling/output", f"{ns}/rig/scene", f"{ns}/rig/transform"} <= topics  # fmt: skip
        # The rig in the bag is this rig: it started from its own tilt and ended level.
        (tx0, ty0), (tx1, ty1) = first_and_last(bag, f"{ns}/rig/true_inclination")
        assert abs(tx0 - start[0]) < 0.3 and abs(ty0 - start[1]) < 0.3, (ns, tx0, ty0)
        assert abs(tx1) < 0.2 and abs(ty1) < 0.2
        units_final[ns] = first_and_last(bag, f"{ns}/rig/joint_states")[1]
    # Opposite start tilts need opposite unit moves: each controller drove only its own rig.
    a, b = units_final["/cellA"], units_final["/cellB"]
    assert all(x * y < 0 for x, y in zip(a, b, strict=True)), units_final
