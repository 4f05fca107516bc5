"""A 3-D snapshot of rig/scene for a person without Foxglove: MarkerArray -> PNG (matplotlib).

Draws the marker types the rig publishes (CUBE, SPHERE, LINE_STRIP, LINE_LIST, ARROW,
TEXT_VIEW_FACING) from any object shaped like visualization_msgs/MarkerArray, so a message
from rclpy or one deserialised from a bag by rosbags draws the same. Positions are taken
as given in their frame; the rig puts every marker in ``world``.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from visualization_msgs.msg import Marker

_PT_PER_M = 400.0  # line width and marker size on the page per metre of the scene
_CUBE_FACES = ((0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5))


def rotation(q: Any) -> np.ndarray:
    """Rotation matrix of a geometry_msgs/Quaternion (normalised here)."""
    x, y, z, w = np.array([q.x, q.y, q.z, q.w], float) / np.linalg.norm([q.x, q.y, q.z, q.w])
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def _xyz(p: Any) -> np.ndarray:
    return np.array([p.x, p.y, p.z], float)


def cube_corners(marker: Any) -> np.ndarray:
    """The 8 corners (8, 3) of a CUBE marker, in its frame."""
    half = 0.5 * _xyz(marker.scale)
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    corners: np.ndarray = (
        _xyz(marker.pose.position) + (signs * half) @ rotation(marker.pose.orientation).T
    )
    return corners


def draw(ax: Any, markers: Any, rope_shown_m: float | None = None) -> str:
    """Draw a MarkerArray on a 3-D axes; returns its text markers' lines (for a title).

    With ``rope_shown_m`` the rig's hoist rope is drawn only that far up from the hook and
    its trolley not at all, so that the table, 2 m below the trolley, fills the view.
    """
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    texts, points = [], []
    for m in markers.markers:
        if m.action == Marker.DELETEALL or (rope_shown_m is not None and m.ns == "trolley"):
            continue
        rgba = (m.color.r, m.color.g, m.color.b, m.color.a)
        if m.type == Marker.CUBE:
            c = cube_corners(m)
            faces = [[c[i] for i in face] for face in _CUBE_FACES]
            ax.add_collection3d(
                Poly3DCollection(faces, facecolor=rgba, edgecolor=(0, 0, 0, 0.3), linewidth=0.3)
            )
            points.append(c)
        elif m.type == Marker.SPHERE:
            p = _xyz(m.pose.position)
            ax.scatter(*p, s=(_PT_PER_M * m.scale.x) ** 2 / 4, color=[rgba], depthshade=False)
            points.append(p[None])
        elif m.type in (Marker.LINE_STRIP, Marker.LINE_LIST):
            line = np.array([_xyz(p) for p in m.points])
            if rope_shown_m is not None and m.ns == "rope" and len(line) == 2:
                top, hook = line
                line = np.stack(
                    [hook + rope_shown_m * (top - hook) / np.linalg.norm(top - hook), hook]
                )
            pairs = (
                [line]
                if m.type == Marker.LINE_STRIP
                else [line[i : i + 2] for i in range(0, len(line), 2)]
            )
            for seg in pairs:
                ax.plot(*seg.T, color=rgba, linewidth=max(0.5, _PT_PER_M * m.scale.x / 2))
            points.append(line)
        elif m.type == Marker.ARROW and len(m.points) == 2:
            start, end = (_xyz(p) for p in m.points)
            ax.quiver(*start, *(end - start), color=rgba, linewidth=1.5, arrow_length_ratio=0.15)
            points.append(np.stack([start, end]))
        elif m.type == Marker.TEXT_VIEW_FACING:
            texts.append(m.text)
    if points:
        _equal_axes(ax, np.concatenate(points))
    return "\n".join(texts)


def _equal_axes(ax: Any, xyz: np.ndarray) -> None:
    """One metre is as long on every axis (a tilt looks as steep as it is)."""
    low, high = xyz.min(axis=0), xyz.max(axis=0)
    centre, half = 0.5 * (low + high), 0.5 * (high - low).max() * 1.05
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")


def write_snapshot(path: Path, views: Sequence[tuple[str, Any]], title: str = "") -> None:
    """One PNG with a 3-D view of each (caption, MarkerArray), side by side."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(5.5 * len(views), 6.0))
    for i, (caption, markers) in enumerate(views):
        ax = fig.add_subplot(1, len(views), i + 1, projection="3d")
        text = draw(ax, markers, rope_shown_m=0.5)
        ax.view_init(elev=18, azim=-62)
        ax.set_title(f"{caption}\n{text}", fontsize=9)
    if title:
        fig.suptitle(title)
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 0.94))
    fig.savefig(path, dpi=110)
    plt.close(fig)
