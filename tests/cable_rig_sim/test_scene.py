"""The 3-D scene: each engine's RigScene against its own physics, the markers against the scene,
and the rig node's rig/scene and rig/transform topics."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from geometry_msgs.msg import TransformStamped
from visualization_msgs.msg import Marker, MarkerArray

from cable_rig_sim.engines import ENGINES, make_rig
from cable_rig_sim.node import CableRigSimNode, stamp_from_seconds
from cable_rig_sim.params import RigParams, diagonals
from cable_rig_sim.scene import RigScene
from cable_rig_sim.scene_markers import SLACK, WORLD_FRAME, body_transform, scene_markers
from leveling_common.interface import BODY_TRANSFORM, SCENE
from tests.cable_rig_sim.crossval import SLACK_CASE, SLACK_UNITS_M
from tests.ros_harness import Nodes, params

START = RigParams(initial_tilt_deg=(5.8, 2.7), added_weights=((5.0, 0.3, -0.1, -0.05),))


def _moved(engine: str, params: RigParams, units_m: np.ndarray, seconds: float) -> Any:
    rig = make_rig(engine, params)
    rig.command(units_m)
    for _ in range(round(seconds / 0.01)):
        rig.step(0.01)
    return rig


def _tilt_from_corners(scene: RigScene) -> np.ndarray:
    """[theta_x, theta_y] from the drawn corners: the rise of diagonals D2 (D->B), D1 (C->A)."""
    a, b, c, d = scene.corners_m
    rise = [(b - d)[2] / np.linalg.norm(b - d), (a - c)[2] / np.linalg.norm(a - c)]
    return np.arcsin(rise)


@pytest.mark.parametrize("engine", ENGINES)
def test_the_scene_is_the_rigid_body_the_engine_moves(engine: str) -> None:
    """Mid-motion (units moving, the load swinging): the drawn corners are the table's rectangle,
    their diagonals rise by the true tilt, the rope keeps its length, the sliders sit on
    the diagonals at the sliders' positions and the weights where they were placed."""
    rig = _moved(engine, START, np.array([0.03, -0.02]), 0.7)
    assert np.max(np.abs(rig.unit_vel_m_s)) > 0.0  # still moving
    s = rig.scene()
    a, b = START.half_length_m, START.half_width_m
    body = (s.corners_m - s.origin_m) @ s.rotation  # back into the body frame
    expected = [[a, b, 0.0], [-a, b, 0.0], [-a, -b, 0.0], [a, -b, 0.0]]
    np.testing.assert_allclose(body, expected, atol=1e-9)
    np.testing.assert_allclose(_tilt_from_corners(s), rig.true_tilt_rad, atol=1e-9)
    np.testing.assert_allclose(s.rotation @ s.rotation.T, np.eye(3), atol=1e-12)
    assert np.linalg.norm(s.orientation_xyzw) == pytest.approx(1.0, abs=1e-12)
    assert np.linalg.norm(s.hook_m - s.trolley_m) == pytest.approx(START.rope_length_m, abs=1e-9)
    np.testing.assert_allclose(s.normal, s.rotation[:, 2])
    e1, e2 = diagonals(START)
    sliders_body = (s.sliders_m - s.origin_m) @ s.rotation
    np.testing.assert_allclose(sliders_body, -rig.slider_pos_m[:, None] * [e1, e2], atol=1e-9)
    np.testing.assert_allclose(
        (s.weights_m - s.origin_m) @ s.rotation, [[0.3, -0.1, -0.05]], atol=1e-9
    )
    # Native: the tracked statics the dynamics runs on (one Newton step per substep), within
    # 1e-5 of a full solve while the units move; MuJoCo: its tendons' stretch, both ways.
    np.testing.assert_allclose(s.leg_tensions_n, rig.leg_tensions_n, rtol=1e-5)
    np.testing.assert_allclose(s.true_tilt_rad, rig.true_tilt_rad)


@pytest.mark.parametrize("engine", ENGINES)
def test_at_rest_the_load_hangs_straight_below_the_trolley(engine: str) -> None:
    s = make_rig(engine, START).scene()
    assert np.linalg.norm(s.hook_m[:2]) < 1e-6  # the rope hangs vertically
    assert np.linalg.norm(s.cog_m[:2] - s.hook_m[:2]) < 1e-6  # G straight below the hook
    assert s.cog_m[2] < s.origin_m[2] < s.hook_m[2] < s.trolley_m[2]


def test_native_legs_are_stretched_by_their_tension_and_slack_where_the_statics_say() -> None:
    """Native engine: a taut leg's drawn length is its unstretched length plus T/k; with the
    crossval's slack case the slack legs are those the statics find slack, and no longer."""
    for rig_params, units in ((START, np.array([0.03, -0.02])), (SLACK_CASE, SLACK_UNITS_M)):
        rig = _moved("native", rig_params, units, 8.0)
        s = rig.scene()
        u = rig.slider_pos_m
        l0 = rig_params.leg_rest_length_m
        unstretched = np.array([l0 - u[0], l0 - u[1], l0 + u[0], l0 + u[1]])
        drawn = np.linalg.norm(s.corners_m - s.hook_m, axis=1)
        tension = rig.rest_pose_at(u)[1]
        np.testing.assert_array_equal(s.slack, tension <= 0.0)
        taut = ~s.slack
        stretch = (drawn - unstretched)[taut]
        k = rig_params.leg_stiffness_n_per_m
        np.testing.assert_allclose(stretch, tension[taut] / k, atol=1e-6)
        assert np.all(drawn[s.slack] <= unstretched[s.slack] + 1e-9)
    assert s.slack.any()  # the slack case has a slack leg


def test_the_engines_draw_the_same_rig() -> None:
    """The same commands on both engines: every part within 2 mm (they agree on the statics to
    1e-8 deg and on the motion to 0.01 deg, docs/rig.md)."""
    scenes = [_moved(e, START, np.array([0.03, -0.02]), 2.0).scene() for e in ENGINES]
    for name in ("origin_m", "hook_m", "corners_m", "sliders_m", "cog_m", "weights_m"):
        np.testing.assert_allclose(getattr(scenes[0], name), getattr(scenes[1], name), atol=2e-3)
    np.testing.assert_array_equal(scenes[0].slack, scenes[1].slack)


def _by_ns(markers: MarkerArray) -> dict[str, list[Marker]]:
    out: dict[str, list[Marker]] = {}
    for m in markers.markers:
        out.setdefault(m.ns, []).append(m)
    return out


def _xyz(p: Any) -> np.ndarray:
    return np.array([p.x, p.y, p.z])


@pytest.mark.parametrize("engine", ENGINES)
def test_markers_draw_the_scene(engine: str) -> None:
    rig = _moved(engine, SLACK_CASE, SLACK_UNITS_M, 8.0)
    s = rig.scene()
    markers = scene_markers(s, stamp_from_seconds(1.5))
    first = markers.markers[0]
    assert first.action == Marker.DELETEALL  # clears what a payload change removed
    for m in markers.markers:
        assert m.header.frame_id == WORLD_FRAME  # one frame: renders with no transform
        assert (m.header.stamp.sec, m.header.stamp.nanosec) == (1, 500_000_000)
        q = m.pose.orientation
        assert math.isclose(math.hypot(q.x, q.y, q.z, q.w), 1.0, abs_tol=1e-9)
        assert m.color.a > 0.0
    ns = _by_ns(markers)
    for leg, corner, slack in zip(ns["legs"], s.corners_m, s.slack, strict=True):
        np.testing.assert_allclose(_xyz(leg.points[0]), s.hook_m, atol=1e-6)
        np.testing.assert_allclose(_xyz(leg.points[1]), corner, atol=1e-6)
        red = (leg.color.r, leg.color.g, leg.color.b, leg.color.a) == SLACK
        assert red == slack
    assert sum(s.slack) >= 1
    rope = ns["rope"][0]
    np.testing.assert_allclose([_xyz(p) for p in rope.points], [s.trolley_m, s.hook_m], atol=1e-6)
    normal = ns["normal"][0]
    start, end = (_xyz(p) for p in normal.points)
    np.testing.assert_allclose(start, s.origin_m, atol=1e-6)
    # World up in the body frame, n, from the true tilts: e1 . n = sin theta_y, e2 . n =
    # sin theta_x; the drawn normal leans from vertical by acos(n_z).
    e1, e2 = diagonals(SLACK_CASE)
    n_xy = np.linalg.solve([e1[:2], e2[:2]], np.sin(s.true_tilt_rad[::-1]))
    drawn_tilt = np.arccos((end - start)[2] / np.linalg.norm(end - start))
    assert drawn_tilt == pytest.approx(np.arccos(np.sqrt(1.0 - n_xy @ n_xy)), abs=1e-9)
    np.testing.assert_allclose((end - start) / np.linalg.norm(end - start), s.normal, atol=1e-6)
    vertical = ns["vertical"][0]
    np.testing.assert_allclose(_xyz(vertical.points[1]) - _xyz(vertical.points[0]), [0, 0, 0.6])
    for slider, where in zip(ns["sliders"], s.sliders_m, strict=True):
        np.testing.assert_allclose(_xyz(slider.pose.position), where + 0.02 * s.normal, atol=1e-6)
    np.testing.assert_allclose(_xyz(ns["cog"][0].pose.position), s.cog_m, atol=1e-6)
    assert "theta_x" in ns["tilt"][0].text
    tf = body_transform(s, stamp_from_seconds(1.5), "payload")
    assert (tf.header.frame_id, tf.child_frame_id) == (WORLD_FRAME, "payload")
    t = tf.transform.translation
    np.testing.assert_allclose([t.x, t.y, t.z], s.origin_m)


class _SceneHarness(Nodes):
    def __init__(self, context: Any, overrides: dict[str, Any]) -> None:
        super().__init__(context)
        base = {"wall_timer": False, "publish_clock": True, "initial_tilt_deg": [2.0, -1.0]}
        self.rig = self.add(
            CableRigSimNode(context=context, parameter_overrides=params({**base, **overrides}))
        )
        self.scenes: list[MarkerArray] = []
        self.transforms: list[TransformStamped] = []
        self.probe.create_subscription(MarkerArray, "/" + SCENE, self.scenes.append, 100)
        self.probe.create_subscription(
            TransformStamped, "/" + BODY_TRANSFORM, self.transforms.append, 100
        )


def test_the_rig_node_publishes_the_scene_at_its_rate_on_its_clock(ros_context: Any) -> None:
    h = _SceneHarness(ros_context, {"scene_rate_hz": 10.0})
    try:
        h.spin_until(lambda: h.rig.count_subscribers("/" + SCENE) >= 1)
        for _ in range(100):  # 1 s at the default 100 Hz
            h.rig.advance()
        h.spin_until(lambda: len(h.transforms) >= 10)
        h.drain()
        assert len(h.scenes) == len(h.transforms) == 10
        stamps = [m.markers[0].header.stamp for m in h.scenes]
        times = [st.sec + st.nanosec * 1e-9 for st in stamps]
        np.testing.assert_allclose(np.diff(times), 0.1, atol=1e-6)
        last, scene = h.scenes[-1], h.rig.rig.scene()
        legs = [m for m in last.markers if m.ns == "legs"]
        np.testing.assert_allclose(_xyz(legs[0].points[1]), scene.corners_m[0], atol=1e-6)
        assert h.transforms[-1].child_frame_id == "payload"
    finally:
        h.close()


def test_scene_rate_zero_publishes_no_scene(ros_context: Any) -> None:
    h = _SceneHarness(ros_context, {"scene_rate_hz": 0.0})
    try:
        for _ in range(30):
            h.rig.advance()
        h.drain()
        assert h.rig.count_publishers("/" + SCENE) == 0 and not h.scenes
    finally:
        h.close()
