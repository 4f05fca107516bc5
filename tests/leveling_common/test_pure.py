"""The pure pieces of leveling_common: name resolution, wire layouts, checks, ownership."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from leveling_common import interface as wire
from leveling_common.ownership import CommandOwnership
from leveling_common.validation import (
    all_finite,
    distinct_names,
    finite,
    non_negative_finite,
    positive_finite,
)


@pytest.mark.parametrize(
    ("name", "namespace", "node", "resolved"),
    [
        ("rig/imu", "/", "cable_rig_sim", "/rig/imu"),
        ("rig/imu", "/cellA", "cable_rig_sim", "/cellA/rig/imu"),
        ("~/enable", "/", "leveling_controller", "/leveling_controller/enable"),
        ("~/enable", "/cellA", "leveling_controller", "/cellA/leveling_controller/enable"),
        ("/diagnostics", "/cellA", "x", "/diagnostics"),
    ],
)
def test_names_resolve_as_rcl_does(name: str, namespace: str, node: str, resolved: str) -> None:
    assert wire.resolve(name, namespace, node) == resolved


def test_status_subject_reads_new_and_old_status_names() -> None:
    assert wire.status_subject("/cellA/leveling_controller: leveling") == "leveling"
    assert wire.status_subject("leveling_controller: leveling") == "leveling"  # old bags
    assert wire.status_name("/cellA/cable_rig_sim", "rig") == "/cellA/cable_rig_sim: rig"


def test_joint_positions_by_name_and_refusals() -> None:
    pos = wire.joint_positions(["unit_y", "unit_x"], [0.2, 0.1])
    assert pos == (0.1, 0.2)
    assert wire.joint_positions(["unit_x"], [0.1]) is None
    assert wire.joint_positions(["unit_x", "unit_y"], [0.1]) is None
    assert wire.joint_positions(["unit_x", "unit_y"], [0.1, math.nan]) is None
    assert wire.joint_positions(["a", "b"], [1.0, 2.0], joints=("b", "a")) == (2.0, 1.0)


def test_output_message_is_labelled_in_its_layout() -> None:
    values = wire.output_values_m([1.0, 2.0], [0.5, 1.5], [1.5, 2.5])
    assert values.tolist() == pytest.approx([1e-3, 2e-3, 0.5e-3, 1.5e-3, 1.5e-3, 2.5e-3])
    msg = wire.output_message(values)
    assert wire.output_labels(msg) == wire.OUTPUT_LABELS
    assert msg.layout.dim[0].size == 6 and list(msg.data) == values.tolist()


@dataclass
class Config:
    a: object = 1.0
    b: object = 0.0


@pytest.mark.parametrize(
    ("check", "a", "message"),
    [
        (positive_finite, 0.0, "a must be a positive finite number, got 0.0"),
        (positive_finite, math.inf, "a must be a positive finite number, got inf"),
        (positive_finite, True, "a must be a number, got True"),
        (positive_finite, "1", "a must be a number, got '1'"),
        (non_negative_finite, -1.0, "a must be a non-negative finite number, got -1.0"),
        (finite, math.nan, "a must be a finite number, got nan"),
    ],
)
def test_checks_name_the_field(check: object, a: object, message: str) -> None:
    with pytest.raises(ValueError) as info:
        check(Config(a=a), "a", "b")  # type: ignore[operator]
    assert str(info.value) == message


def test_distinct_names() -> None:
    @dataclass
    class Joints:
        names: tuple[str, ...]

    distinct_names(Joints(("a", "b")), "names", 2)
    for bad in (("a",), ("a", "a"), ("a", "")):
        with pytest.raises(ValueError, match=r"names must be 2 different names, got"):
            distinct_names(Joints(bad), "names", 2)


def test_all_finite_looks_into_nested_values_and_lets_unset_ones_pass() -> None:
    all_finite(Config(a=((1.0, 2), [3.0]), b=None))
    for bad in (((1.0, math.nan),), [(0.0,), (math.inf,)], True, "1"):
        with pytest.raises(ValueError) as info:
            all_finite(Config(b=bad))
        assert str(info.value) == f"b must hold finite numbers, got {bad!r}"


def test_checks_pass_good_values() -> None:
    positive_finite(Config(a=2), "a")
    non_negative_finite(Config(), "a", "b")
    finite(Config(a=-3.0), "a", "b")


def test_the_first_publisher_owns_until_silent_for_the_timeout() -> None:
    owner = CommandOwnership(timeout_s=1.0)
    assert owner.offer(b"A", 0.0) and owner.owner == b"A"
    assert not owner.offer(b"B", 0.5)  # A spoke 0.5 s ago: B is refused
    assert owner.offer(b"A", 1.2)
    assert not owner.offer(b"B", 2.1)  # 0.9 s after A: still A's
    assert owner.rejected == 2 and owner.competitors(2.1) == 1
    assert owner.competitors(3.2) == 0  # B not heard for more than the 1 s window
    assert owner.offer(b"B", 3.3) and owner.owner == b"B"  # A silent 2.1 s: B takes over
    assert not owner.offer(b"A", 3.4)


def test_only_the_owner_can_release() -> None:
    owner = CommandOwnership(timeout_s=10.0)
    owner.offer(b"A", 0.0)
    assert not owner.release(b"B") and owner.owner == b"A"
    assert owner.release(b"A") and owner.owner is None
    assert owner.offer(b"B", 0.1) and owner.owner == b"B"


def test_competitors_counts_distinct_publishers() -> None:
    owner = CommandOwnership(timeout_s=10.0)
    owner.offer(b"A", 0.0)
    for t, who in enumerate([b"B", b"C", b"B", b"D"]):
        owner.offer(who, 0.1 * t)
    assert owner.competitors(0.5) == 3 and owner.rejected == 4
    assert np.isclose(owner.window_s, 1.0)
