"""The rig as visualization_msgs/MarkerArray (rig/scene) and its pose as a transform.

Drawn from an engine's `RigScene`, so what Foxglove or RViz shows is the plant's own state.
Every marker is placed in the world frame (``WORLD_FRAME``: the trolley at the origin, z
up), so the scene needs no transform to render; ``body_transform`` gives world -> the
frame of rig/imu for the panels that show that frame too.
"""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Point, TransformStamped
from visualization_msgs.msg import Marker, MarkerArray

from cable_rig_sim.scene import RigScene

WORLD_FRAME = "world"

TABLE_THICKNESS_M = 0.02
ARROW_LENGTH_M = 0.6  # the table normal and true vertical
_TAUT_WIDTH_M, _SLACK_WIDTH_M = 0.008, 0.004
_UP = np.array([0.0, 0.0, 1.0])

# Colours (r, g, b, a).
WOOD = (0.75, 0.65, 0.5, 1.0)
PAYLOAD = (0.4, 0.5, 0.6, 0.5)
STEEL = (0.5, 0.5, 0.5, 1.0)
SLACK = (1.0, 0.0, 0.0, 1.0)  # a slack leg: red and thin
LOW, HIGH = np.array([0.2, 0.8, 0.2]), np.array([0.1, 0.2, 1.0])  # taut: green -> blue
SLIDER = (0.2, 0.4, 0.9, 1.0)
SENSOR = (0.95, 0.6, 0.1, 1.0)
NORMAL = (0.8, 0.1, 0.8, 1.0)  # magenta: the table's normal
VERTICAL = (0.1, 0.1, 0.1, 1.0)  # black: true vertical
COG = (1.0, 0.85, 0.0, 1.0)


def leg_colour(tension_n: float, load_weight_n: float) -> tuple[float, float, float, float]:
    """Red when slack; else from green (no load) to blue (half the load on one leg)."""
    if tension_n <= 0.0:
        return SLACK
    share = min(1.0, tension_n / (0.5 * load_weight_n))
    r, g, b = (1.0 - share) * LOW + share * HIGH
    return (float(r), float(g), float(b), 1.0)


def scene_markers(scene: RigScene, stamp: Time) -> MarkerArray:
    """The rig's parts at ``scene``, stamped ``stamp`` (see SceneMarkers)."""
    return SceneMarkers()(scene, stamp)


class SceneMarkers:
    """Draws scenes as MarkerArrays, reusing its Marker objects from one scene to the next:
    rclpy builds a message field by field, and building the markers afresh cost the rig
    node about 1 ms per scene. A published message has been serialised, so the next scene
    may fill the same objects; every field a marker uses is set again each time."""

    def __init__(self) -> None:
        self._made: dict[tuple[str, int], Marker] = {}

    def __call__(self, scene: RigScene, stamp: Time) -> MarkerArray:
        """The rig's parts at ``scene``, stamped ``stamp``; a leading DELETEALL clears
        markers a payload change removed (an added weight taken off)."""
        body = scene.to_world
        quat = tuple(float(v) for v in scene.orientation_xyzw)
        level = (0.0, 0.0, 0.0, 1.0)
        a, b = (float(v) for v in scene.half_size_m)
        cog = scene.payload_cog_body_m
        depth_m = max(2.0 * abs(float(cog[2])), TABLE_THICKNESS_M)
        marker, box, sphere = self._marker, self._box, self._sphere
        markers = [marker(Marker.DELETEALL, "", 0, STEEL)]
        table_centre = body([0.0, 0.0, -TABLE_THICKNESS_M / 2])
        markers.append(box("table", 0, table_centre, quat, (2 * a, 2 * b, TABLE_THICKNESS_M), WOOD))
        # The payload box is centred on its own CoG.
        markers.append(box("payload", 0, body(cog), quat, (a, b, depth_m), PAYLOAD))
        markers.append(sphere("cog", 0, scene.cog_m, 0.05, COG))
        legs = zip(scene.corners_m, scene.leg_tensions_n, strict=True)
        for i, (corner, tension) in enumerate(legs):
            leg = marker(Marker.LINE_STRIP, "legs", i, leg_colour(tension, scene.load_weight_n))
            leg.points = [_point(scene.hook_m), _point(corner)]
            leg.scale.x = _SLACK_WIDTH_M if tension <= 0.0 else _TAUT_WIDTH_M
            markers.append(leg)
        rope = marker(Marker.LINE_STRIP, "rope", 0, STEEL)
        rope.points = [_point(scene.trolley_m), _point(scene.hook_m)]
        rope.scale.x = _TAUT_WIDTH_M
        markers.append(rope)
        markers.append(sphere("hook", 0, scene.hook_m, 0.03, (0.6, 0.1, 0.1, 1.0)))
        trolley_centre = scene.trolley_m + _UP * 0.05
        markers.append(box("trolley", 0, trolley_centre, level, (0.6, 0.16, 0.1), STEEL))
        for i, slider in enumerate(scene.sliders_m):
            lift = scene.normal * 0.02  # on the top surface
            markers.append(box("sliders", i, slider + lift, quat, (0.06, 0.06, 0.04), SLIDER))
        for i, weight in enumerate(scene.weights_m):
            markers.append(sphere("weights", i, weight, 0.06, (0.25, 0.25, 0.25, 1.0)))
        sensor_centre = body([0.0, 0.0, 0.015])
        markers.append(box("inclinometer", 0, sensor_centre, quat, (0.08, 0.08, 0.03), SENSOR))
        markers.append(self._arrow("normal", scene.origin_m, scene.normal, NORMAL))
        markers.append(self._arrow("vertical", scene.origin_m, _UP, VERTICAL))
        text = marker(Marker.TEXT_VIEW_FACING, "tilt", 0, (1.0, 1.0, 1.0, 1.0))
        text.pose.position = _point(scene.origin_m + _UP * (ARROW_LENGTH_M + 0.15))
        theta_x, theta_y = (math.degrees(float(t)) for t in scene.true_tilt_rad)
        text.text = f"theta_x {theta_x:+.3f} deg   theta_y {theta_y:+.3f} deg"
        text.scale.z = 0.08
        markers.append(text)
        for m in markers:
            m.header.stamp = stamp
        return MarkerArray(markers=markers)

    # ------------------------------------------------------------- builders
    def _marker(self, kind: int, ns: str, ident: int, rgba: tuple[float, ...]) -> Marker:
        m = self._made.get((ns, ident))
        if m is None:
            m = self._made[(ns, ident)] = Marker(ns=ns, id=ident)
            m.header.frame_id = WORLD_FRAME
            m.lifetime = Duration()  # until replaced
        m.type = Marker.CUBE if kind == Marker.DELETEALL else kind
        m.action = Marker.DELETEALL if kind == Marker.DELETEALL else Marker.ADD
        o = m.pose.orientation
        o.x, o.y, o.z, o.w = 0.0, 0.0, 0.0, 1.0
        c = m.color
        c.r, c.g, c.b, c.a = rgba
        return m

    def _box(
        self,
        ns: str,
        ident: int,
        centre: np.ndarray,
        quat: tuple[float, ...],
        size: tuple[float, float, float],
        rgba: tuple[float, float, float, float],
    ) -> Marker:
        m = self._marker(Marker.CUBE, ns, ident, rgba)
        m.pose.position = _point(centre)
        o = m.pose.orientation
        o.x, o.y, o.z, o.w = quat
        m.scale.x, m.scale.y, m.scale.z = size
        return m

    def _sphere(
        self,
        ns: str,
        ident: int,
        centre: np.ndarray,
        diameter_m: float,
        rgba: tuple[float, float, float, float],
    ) -> Marker:
        m = self._marker(Marker.SPHERE, ns, ident, rgba)
        m.pose.position = _point(centre)
        m.scale.x = m.scale.y = m.scale.z = diameter_m
        return m

    def _arrow(
        self, ns: str, start: np.ndarray, direction: np.ndarray, rgba: tuple[float, ...]
    ) -> Marker:
        m = self._marker(Marker.ARROW, ns, 0, rgba)
        m.points = [_point(start), _point(start + ARROW_LENGTH_M * direction)]
        m.scale.x, m.scale.y, m.scale.z = 0.015, 0.035, 0.06  # shaft, head diameter, head length
        return m


def body_transform(scene: RigScene, stamp: Time, body_frame: str) -> TransformStamped:
    """world -> ``body_frame`` (the frame of rig/imu and rig/true_inclination)."""
    tf = TransformStamped()
    tf.header.stamp, tf.header.frame_id, tf.child_frame_id = stamp, WORLD_FRAME, body_frame
    t, q = tf.transform.translation, tf.transform.rotation
    t.x, t.y, t.z = (float(v) for v in scene.origin_m)
    q.x, q.y, q.z, q.w = (float(v) for v in scene.orientation_xyzw)
    return tf


# ----------------------------------------------------------------- builders
def _point(xyz: np.ndarray) -> Point:
    return Point(x=float(xyz[0]), y=float(xyz[1]), z=float(xyz[2]))
