"""Experiential (theta, u) pairs from a recorded manual-adjustment session.

Only the measured angles and the joint states are used (what a real rig's bag holds); no
ground truth, no commands. How an adjustment is recognised (docs/training.md has the
picture):

1. The joint-state stream is cut into *rests* (both units still: speed below
   ``rest_speed_m_s`` and position unchanged within ``rest_step_m``) and the *motions*
   between them. A gap in the stream longer than ``gap_s`` (a paused recorder) also ends a
   rest; a motion is only followed across samples without such a gap.
2. Each rest has a *head* reading (mean measured angle over ``head_window_s`` starting
   ``head_delay_s`` after the units stopped: how the payload sits after the jog) and a
   *tail* window (the last ``settle_window_s`` before the units move again).
3. An adjustment starts at a rest whose tail is *settled* (std of each angle at most
   ``settle_std_deg``, the window covered by samples) and *tilted* (an angle beyond
   ``level_deg``), and that is followed by a motion. theta = the tail's mean.
4. It runs on through every rest that is followed by a motion and in which the payload
   was not changed (the tail differs from the head by at most ``jump_deg``): another jog
   or a trim of the same payload. It ends at the first rest that is not followed by a
   motion (a pause of the recorder, the end) or in which the reading jumps (the weights
   were changed: that rest's tail may start the next adjustment). The payload must read
   level there (the head within ``level_deg``); u = unit positions at that rest minus
   those at the start, in mm, and theta_end = that head (where the payload was called
   level: training uses it to tell how far from level it was left).
5. Rejected and counted by reason: ``unsettled_start``, ``no_tilted_start`` (a motion
   from a level payload), ``incomplete`` (not level where the recording breaks off or
   ends), ``interrupted`` (not level when the weights were changed), ``at_stroke`` (a
   unit came within ``stroke_margin_m`` of its stroke end, so u is not what levelling
   needed) and ``out_of_range`` (theta beyond ``max_abs_theta_deg``).
"""

from __future__ import annotations

import csv
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from leveling_common.interface import INCLINATION, JOINT_NAMES, JOINT_STATES, resolve

REASONS = (
    "unsettled_start",
    "no_tilted_start",
    "incomplete",
    "interrupted",
    "at_stroke",
    "out_of_range",
)


class PairsError(ValueError):
    """The recording cannot give pairs (a topic is missing or malformed); says which."""


@dataclass(frozen=True)
class AngleSeries:
    """Measured inclination: times (N,) in s and [theta_x, theta_y] (N, 2) in deg."""

    t_s: np.ndarray
    theta_deg: np.ndarray


@dataclass(frozen=True)
class JointSeries:
    """Joint states: times (M,) in s, positions and velocities (M, 2) of [unit_x, unit_y]."""

    t_s: np.ndarray
    pos_m: np.ndarray
    vel_m_s: np.ndarray  # NaN where the bag has no velocities


@dataclass(frozen=True)
class ExtractionParams:
    """Thresholds of the recognition above (SI units, angles in deg)."""

    rest_speed_m_s: float = 1e-4
    rest_step_m: float = 1e-5
    gap_s: float = 1.0
    settle_window_s: float = 1.5
    settle_std_deg: float = 0.1
    min_coverage: float = 0.7  # of the samples the window should hold at the median rate
    level_deg: float = 0.5
    head_delay_s: float = 0.5
    head_window_s: float = 2.0
    jump_deg: float = 0.4
    max_abs_theta_deg: float = 6.5
    stroke_m: float = 0.15
    stroke_margin_m: float = 0.001


@dataclass(frozen=True)
class Pair:
    """One experiential pair and where it came from (times in s from the recording start)."""

    t_start_s: float  # start of the settled window theta was averaged over
    t_first_motion_s: float
    t_end_s: float  # units at rest at the end
    theta_deg: tuple[float, float]
    u_mm: tuple[float, float]
    motions: int
    theta_end_deg: tuple[float, float]  # the head reading at the end rest, where it read level


@dataclass(frozen=True)
class Extraction:
    """The pairs in recording order and the rejected segments per reason."""

    pairs: list[Pair]
    rejected: dict[str, int] = field(default_factory=dict)

    @property
    def theta_deg(self) -> np.ndarray:
        return np.array([p.theta_deg for p in self.pairs], float).reshape(-1, 2)

    @property
    def u_mm(self) -> np.ndarray:
        return np.array([p.u_mm for p in self.pairs], float).reshape(-1, 2)

    @property
    def theta_end_deg(self) -> np.ndarray:
        return np.array([p.theta_end_deg for p in self.pairs], float).reshape(-1, 2)

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())


@dataclass(frozen=True)
class _Rest:
    first: int  # joint-state sample indexes of the rest, inclusive
    last: int
    linked: bool  # a motion without a gap leads here from the previous rest
    motion_after: bool  # the units move after it (before a gap or the end)


class _Segmenter:
    """Rests of a joint-state series and the angle windows of each."""

    def __init__(self, angles: AngleSeries, joints: JointSeries, p: ExtractionParams) -> None:
        self.a, self.j, self.p = angles, joints, p
        dt = np.diff(angles.t_s)
        self.angle_period_s = float(np.median(dt)) if dt.size else 1.0
        self.rests = self._rests()

    def _rests(self) -> list[_Rest]:
        t, pos, vel, p = self.j.t_s, self.j.pos_m, self.j.vel_m_s, self.p
        step = np.zeros(len(t), bool)
        step[1:] = np.abs(np.diff(pos, axis=0)).max(axis=1) > p.rest_step_m
        fast = np.nan_to_num(np.abs(vel), nan=0.0).max(axis=1) > p.rest_speed_m_s
        moving = step | fast
        gap = np.zeros(len(t), bool)
        gap[1:] = np.diff(t) > p.gap_s
        rests: list[_Rest] = []
        k, n = 0, len(t)
        broken = True  # nothing links to the first rest
        while k < n:
            if moving[k]:
                k += 1
                continue
            first = k
            while k + 1 < n and not moving[k + 1] and not gap[k + 1]:
                k += 1
            last = k
            # After the rest: moving samples up to the next rest, a gap, or the end.
            m = last + 1
            while m < n and moving[m] and not gap[m]:
                m += 1
            rests.append(_Rest(first, last, linked=not broken, motion_after=m > last + 1))
            broken = m >= n or gap[m] or m == last + 1
            k = m
        return rests

    def time(self, index: int) -> float:
        return float(self.j.t_s[index])

    def window(self, t0: float, t1: float) -> np.ndarray:
        lo, hi = np.searchsorted(self.a.t_s, [t0, t1], side="left")
        return self.a.theta_deg[lo:hi]

    def head(self, r: _Rest) -> np.ndarray | None:
        start = self.time(r.first) + self.p.head_delay_s
        end = min(start + self.p.head_window_s, self.time(r.last) + 1e-9)
        w = self.window(start, end)
        return w.mean(axis=0) if len(w) >= 3 else None

    def tail(self, r: _Rest) -> tuple[np.ndarray | None, bool]:
        """Mean of the pre-motion window and whether the payload was settled in it."""
        p = self.p
        end = self.time(r.last) + 1e-9
        w = self.window(end - p.settle_window_s, end)
        if len(w) < 3:
            return None, False
        expected = p.settle_window_s / self.angle_period_s
        settled = (
            end - self.time(r.first) >= p.settle_window_s
            and len(w) >= p.min_coverage * expected
            and float(w.std(axis=0).max()) <= p.settle_std_deg
        )
        return w.mean(axis=0), settled

    def payload_changed(self, r: _Rest) -> bool:
        """The reading moved by more than jump_deg while the units stood: weights changed."""
        head, (tail, _) = self.head(r), self.tail(r)
        if head is None or tail is None:
            return False
        return float(np.abs(tail - head).max()) > self.p.jump_deg

    def followed(self, i: int) -> bool:
        """Rest i leads by a motion (without gap) to rest i + 1."""
        return i + 1 < len(self.rests) and self.rests[i + 1].linked

    def max_abs_pos_m(self, i: int, j: int) -> float:
        return float(np.abs(self.j.pos_m[self.rests[i].first : self.rests[j].last + 1]).max())


def extract_pairs(
    angles: AngleSeries, joints: JointSeries, params: ExtractionParams | None = None
) -> Extraction:
    """Recognise the adjustments of a session (module docstring) and return their pairs."""
    p = params or ExtractionParams()
    seg = _Segmenter(angles, joints, p)
    rests = seg.rests

    def level(theta_deg: np.ndarray) -> bool:
        return float(np.abs(theta_deg).max()) <= p.level_deg

    pairs: list[Pair] = []
    rejected: Counter[str] = Counter()
    i = 0
    while i < len(rests):
        start = rests[i]
        if not start.motion_after:
            i += 1
            continue
        theta, settled = seg.tail(start)
        if theta is not None and level(theta):
            rejected["no_tilted_start"] += 1
            i += 1
            continue
        if not seg.followed(i):  # the motion runs into a gap or the end of the recording
            rejected["incomplete"] += 1
            i += 1
            continue
        j, motions = i + 1, 1
        while seg.followed(j) and not seg.payload_changed(rests[j]):
            j, motions = j + 1, motions + 1  # the same payload: another jog or a trim
        reason: str | None = None
        end = seg.head(rests[j])
        if end is None or not level(end):
            reason = "interrupted" if seg.payload_changed(rests[j]) else "incomplete"
        elif theta is None or not settled:  # no start reading is never settled
            reason = "unsettled_start"
        elif seg.max_abs_pos_m(i, j) >= p.stroke_m - p.stroke_margin_m:
            reason = "at_stroke"
        elif float(np.abs(theta).max()) > p.max_abs_theta_deg:
            reason = "out_of_range"
        else:
            u = (joints.pos_m[rests[j].first] - joints.pos_m[start.last]) * 1e3
            pairs.append(
                Pair(
                    t_start_s=seg.time(start.last) - p.settle_window_s,
                    t_first_motion_s=seg.time(start.last + 1),
                    t_end_s=seg.time(rests[j].first),
                    theta_deg=(float(theta[0]), float(theta[1])),
                    u_mm=(float(u[0]), float(u[1])),
                    motions=motions,
                    theta_end_deg=(float(end[0]), float(end[1])),
                )
            )
        if reason is not None:
            rejected[reason] += 1
        # The end rest may hold the next payload's start; a broken-off one cannot.
        i = j + 1 if reason == "incomplete" else j
    return Extraction(pairs, {r: rejected.get(r, 0) for r in REASONS})


def read_bag_series(
    path: Path, angle_topic: str = resolve(INCLINATION), joint_topic: str = resolve(JOINT_STATES)
) -> tuple[AngleSeries, JointSeries]:
    """Angle and joint-state series of a bag, times in s from the bag's first message.

    Log times are used for both topics: one recorder clock orders them consistently. Only
    these two topics are read, as raw CDR, and each is decoded at once (training.cdr).

    Raises:
        BagError: the bag cannot be read.
        PairsError: a topic is missing or its messages are not what the rig publishes.
    """
    from leveling_bag.reader import BagReader

    from .cdr import CdrError, decode_joint_states, decode_vector3_stamped

    with BagReader(path) as bag:
        for topic, kind, wanted in (
            (angle_topic, "angle", "geometry_msgs/msg/Vector3Stamped"),
            (joint_topic, "joint-state", "sensor_msgs/msg/JointState"),
        ):
            if topic not in bag.topics:
                raise PairsError(f"{path}: no {kind} topic {topic} (topics: {sorted(bag.topics)})")
            if bag.topics[topic].type != wanted:
                raise PairsError(f"{path}: {topic} is {bag.topics[topic].type}, expected {wanted}")
        t0 = bag.start_ns
        times: dict[str, list[int]] = {angle_topic: [], joint_topic: []}
        datas: dict[str, list[bytes]] = {angle_topic: [], joint_topic: []}
        for m in bag.messages([angle_topic, joint_topic]):
            times[m.topic].append(m.log_time_ns)
            datas[m.topic].append(m.data)
    at, jt = ((np.array(times[k], np.int64) - t0) * 1e-9 for k in (angle_topic, joint_topic))
    if len(at) < 2 or len(jt) < 2:
        raise PairsError(f"{path}: too few messages on {angle_topic} or {joint_topic}")
    try:
        theta_rad = decode_vector3_stamped(datas[angle_topic], angle_topic)[:, :2]
        rows = decode_joint_states(datas[joint_topic], JOINT_NAMES, joint_topic)
    except CdrError as exc:
        raise PairsError(f"{path}: {exc}") from None
    return AngleSeries(at, np.degrees(theta_rad)), JointSeries(jt, rows[:, :2], rows[:, 2:])


def write_pairs_csv(path: Path, extraction: Extraction) -> None:
    """pairs.csv: one row per pair, in training order."""
    with path.open("w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(
            ["index", "t_start_s", "t_first_motion_s", "t_end_s",
             "theta_x_deg", "theta_y_deg", "u_x_mm", "u_y_mm", "motions",
             "theta_end_x_deg", "theta_end_y_deg"]
        )  # fmt: skip
        for k, pr in enumerate(extraction.pairs):
            w.writerow(
                [k, f"{pr.t_start_s:.3f}", f"{pr.t_first_motion_s:.3f}", f"{pr.t_end_s:.3f}",
                 f"{pr.theta_deg[0]:.4f}", f"{pr.theta_deg[1]:.4f}",
                 f"{pr.u_mm[0]:.4f}", f"{pr.u_mm[1]:.4f}", pr.motions,
                 f"{pr.theta_end_deg[0]:.4f}", f"{pr.theta_end_deg[1]:.4f}"]
            )  # fmt: skip
