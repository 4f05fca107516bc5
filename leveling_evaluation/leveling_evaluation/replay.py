"""Offline replay of the controller: run the levelling policy over a recorded run.

The bag's /rig/inclination and /rig/joint_states drive a fresh `LevelingPolicy` the way
`leveling_controller.node` drives it: every angle sample goes to ``add_sample`` at the time
the node received it and is followed by a ``step`` at that time, ``step`` also runs on the
node's timer grid, and joint states are kept with the time of the first step after them
(stale ``joint_timeout_s`` later). Each tick's outcome (of its step or steps) is
compared with what the node published at that tick: /rig/position_commands,
/leveling/output and the state in its /diagnostics. Replaying a run with the model it was
recorded with reproduces its commands to floating-point precision (docs/replay.md); a new
model shows what it would have done on the same inputs::

    result = replay_bag("bags/run1", load_inverse_model("", "t1fnn"))
    result.summary.max_command_diff_mm, result.summary.state_agreement

How the node's view is rebuilt from the bag (the bag holds what was published, not when
the node took it):

* Clock. ``sim``: the node ran with use_sim_time; its time at any moment is the latest
  /clock logged before it (log time is the receive time, so log order is publication
  order); a bag without /clock takes it from the joint-state stamps (the rig stamps them
  with the sim time it publishes). ``wall``: the node's time is the message's log time.
  ``auto`` picks ``sim`` when the controller's /diagnostics stamps follow that sim clock
  rather than the wall clock (without diagnostics: when the bag has /clock).
* Ticks. Every angle sample's arrival, and rcl's timer: the first at one period after the
  start (sim time starts at 0), the next one period later, skipping whole periods the clock
  jumped over; a sim-time tick reads the /clock value that made it due. A sample and a
  timer tick at the same sim time are one tick: the node's two steps there, in either
  order, decide the same (the sample's step decides; the other finds nothing new).
  In wall mode the timer grid's phase comes from the controller's /diagnostics stamps away
  from samples (its clock at a timer tick); a timer tick's time is its diagnostics stamp,
  else its first publication's log time, else its grid point. An output goes to the
  sample before it (decisions are samples' steps), a command to the sample of an output
  logged with it, and any other publication to the later of the latest sample and the
  timer tick before it (approximate: a wall timer fires late by a varying amount).
* Ties. A joint state received at the same sim time as a tick may have been taken before
  or after the tick (executor order). Messages logged after the tick's own publications
  were certainly taken after it; for the rest a convention applies, and ``auto`` infers it
  from the recording without the model: ``target - position`` of a recorded command is
  ``step_fraction * (u - u(0))`` with one constant u(0) for the whole run.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from leveling_bag.errors import BagError
from leveling_bag.reader import BagReader, Damage
from leveling_common import interface as wire
from leveling_common.validation import positive_finite
from leveling_controller.policy import (
    Decision,
    InverseModel,
    Keepalive,
    LevelingPolicy,
    PolicyConfig,
    State,
)

__all__ = [
    "ClockMode",
    "ReplayError",
    "ReplayOptions",
    "ReplayResult",
    "ReplaySummary",
    "StepRecord",
    "Tie",
    "Topics",
    "read_events",
    "replay_bag",
    "replay_events",
]

ClockMode = Literal["auto", "sim", "wall"]
Tie = Literal["auto", "before", "after"]
_NS = 1_000_000_000
# Wall mode: a sample's step publishes within _LATE_NS of the recorder's log of the sample
# (p99 latency 4-6 ms, docs/controller.md), its report within _NEAR_NS of it.
_LATE_NS = 10_000_000
_NEAR_NS = 5_000_000


class ReplayError(BagError):
    """The bag cannot be replayed (a topic is missing or unusable); says which and why."""


@dataclass(frozen=True)
class Topics:
    """Topic names of the run (the defaults of the architecture contract)."""

    inclination: str = wire.resolve(wire.INCLINATION)
    joint_states: str = wire.resolve(wire.JOINT_STATES)
    commands: str = wire.resolve(wire.POSITION_COMMANDS)
    output: str = wire.resolve(wire.OUTPUT)
    diagnostics: str = wire.DIAGNOSTICS
    clock: str = wire.CLOCK


@dataclass(frozen=True)
class ReplayOptions:
    """How the node ran: its rate, freshness limit, tuning, clock and joint-state tie.

    Attributes:
        rate_hz: the node's ``rate_hz`` parameter.
        joint_timeout_s: the node's ``joint_timeout_s`` parameter.
        command_keepalive_s: the node's ``command_keepalive_s`` parameter.
        policy: the node's tuning (its PolicyConfig parameters).
        clock: ``sim``, ``wall`` or ``auto`` (see the module docstring).
        joint_tie: joint states at a tick's sim time: taken ``before`` or ``after`` it.
        topics: topic names.
        max_gap_s: a longer jump in log time between two messages is refused rather than
            ticked through (a bad timestamp would otherwise mean hours of empty ticks).
    """

    rate_hz: float = 50.0
    joint_timeout_s: float = 0.5
    command_keepalive_s: float = 0.5
    policy: PolicyConfig = field(default_factory=PolicyConfig)
    clock: ClockMode = "auto"
    joint_tie: Tie = "auto"
    topics: Topics = field(default_factory=Topics)
    max_gap_s: float = 60.0

    def __post_init__(self) -> None:
        positive_finite(self, "rate_hz", "joint_timeout_s", "command_keepalive_s", "max_gap_s")
        if self.clock not in ("auto", "sim", "wall"):
            raise ValueError(f"clock must be auto, sim or wall, got {self.clock!r}")
        if self.joint_tie not in ("auto", "before", "after"):
            raise ValueError(f"joint_tie must be auto, before or after, got {self.joint_tie!r}")


@dataclass(frozen=True)
class Event:
    """One recorded message, reduced to what the replay needs.

    Attributes:
        kind: ``clock``, ``inclination``, ``joints``, ``command``, ``output`` or ``diag``.
        log_ns: log (receive) time.
        value: clock ns (clock); theta_deg (2,) (inclination); positions m (2,) or None for
            an unusable joint state (joints); target m (command); the six values m
            (output); the state name (diag).
        stamp_ns: header stamp where the message has one (diag: the node's clock at a tick).
    """

    kind: str
    log_ns: int
    value: Any
    stamp_ns: int = 0


@dataclass(frozen=True)
class StepRecord:
    """One control tick where the node or the replay published something.

    Positions and outputs in m as on the topics; differences in mm. A difference is NaN
    when only one side published.
    """

    t_s: float
    state: str
    reason: str
    replay_target_m: np.ndarray | None
    recorded_target_m: np.ndarray | None
    replay_output_m: np.ndarray | None
    recorded_output_m: np.ndarray | None
    recorded_state: str | None = None

    @property
    def command_diff_mm(self) -> float:
        """max |replayed - recorded target| over both units, mm."""
        return _max_diff_mm(self.replay_target_m, self.recorded_target_m)

    @property
    def output_diff_mm(self) -> float:
        """max |replayed - recorded output| over the six values, mm."""
        return _max_diff_mm(self.replay_output_m, self.recorded_output_m)


@dataclass(frozen=True)
class ReplaySummary:
    """Agreement of a replay with the recording.

    Attributes:
        ticks: control ticks replayed.
        decisions: ticks where the replay or the node published a command or an output.
        replay_commands, recorded_commands: commands on each side.
        replay_outputs, recorded_outputs: outputs on each side.
        matched_commands, matched_outputs: ticks where both sides published one.
        max_command_diff_mm: over the matched commands (0 when none).
        max_output_diff_mm: over the matched outputs (0 when none).
        states_compared: recorded /diagnostics states matched to a replayed tick.
        states_agreeing: of those, how many equal the replay's state at that tick.
        unmatched_recorded: recorded publications no replayed tick explains.
        clock: the clock mode used; joint_tie: the convention used.
    """

    ticks: int
    decisions: int
    replay_commands: int
    recorded_commands: int
    replay_outputs: int
    recorded_outputs: int
    matched_commands: int
    matched_outputs: int
    max_command_diff_mm: float
    max_output_diff_mm: float
    states_compared: int
    states_agreeing: int
    unmatched_recorded: int
    clock: str
    joint_tie: str

    @property
    def state_agreement(self) -> float:
        """Fraction of compared states that agree (1.0 when none were compared)."""
        return self.states_agreeing / self.states_compared if self.states_compared else 1.0

    @property
    def timing_mismatches(self) -> int:
        """Commands and outputs published at a tick by one side only."""
        return (
            self.replay_commands
            + self.recorded_commands
            - 2 * self.matched_commands
            + self.replay_outputs
            + self.recorded_outputs
            - 2 * self.matched_outputs
        )

    def lines(self) -> list[str]:
        """The summary for people, one fact per line."""
        return [
            f"clock {self.clock}, joint-state tie {self.joint_tie}",
            f"ticks {self.ticks}, decisions {self.decisions}",
            f"commands: replayed {self.replay_commands}, recorded {self.recorded_commands}, "
            f"at the same tick {self.matched_commands}, max |difference| "
            f"{self.max_command_diff_mm:.3g} mm",
            f"outputs: replayed {self.replay_outputs}, recorded {self.recorded_outputs}, "
            f"at the same tick {self.matched_outputs}, max |difference| "
            f"{self.max_output_diff_mm:.3g} mm",
            f"states: {self.states_agreeing}/{self.states_compared} recorded states agree",
            f"publications at one side only: {self.timing_mismatches}; recorded ones off the "
            f"tick grid: {self.unmatched_recorded}",
        ]


@dataclass(frozen=True)
class ReplayResult:
    """Per-decision records (in time order) and their summary."""

    records: list[StepRecord]
    summary: ReplaySummary


# ---------------------------------------------------------------------------- reading
def read_events(
    bag_path: str | Path,
    topics: Topics | None = None,
    on_damage: Callable[[Damage], None] | None = None,
) -> list[Event]:
    """The messages a replay needs, decoded, in log-time order.

    ``on_damage``: skip damaged chunks and report each to it (None: refuse the bag).

    Raises:
        BagError: The bag cannot be read.
        ReplayError: It lacks /rig/inclination, /rig/joint_states, or both of the
            controller's outputs (commands and /leveling/output).
    """
    names = topics or Topics()
    with BagReader(bag_path, on_damage=on_damage) as bag:
        present = set(bag.topics)
        needed = [names.inclination, names.joint_states]
        missing = [t for t in needed if t not in present]
        if names.commands not in present and names.output not in present:
            missing.append(f"{names.commands} or {names.output}")
        if missing:
            raise ReplayError(
                f"{bag_path}: no {', '.join(missing)} to replay "
                f"(topics: {', '.join(sorted(present)) or 'none'})"
            )
        wanted = [t for t in vars(names).values() if t in present]
        return [e for m, msg in bag.decoded(wanted) if (e := _event(names, m, msg)) is not None]


def _event(names: Topics, m: Any, msg: Any) -> Event | None:
    topic, log_ns = m.topic, m.log_time_ns
    if topic == names.clock:
        return Event("clock", log_ns, _time_ns(msg.clock))
    if topic == names.inclination:
        theta = (math.degrees(msg.vector.x), math.degrees(msg.vector.y))  # as the node does
        return Event("inclination", log_ns, theta, _time_ns(msg.header.stamp))
    if topic == names.joint_states:
        pos = wire.joint_positions(msg.name, msg.position)  # None: the node ignores it
        return Event("joints", log_ns, pos, _time_ns(msg.header.stamp))
    if topic == names.commands:
        if not msg.data:  # a release (disabled, or the node ending): no target to compare
            return None
        return Event("command", log_ns, np.asarray(msg.data, dtype=float))
    if topic == names.output:
        return Event("output", log_ns, np.asarray(msg.data, dtype=float))
    if topic == names.diagnostics:
        for status in msg.status:
            if wire.status_subject(status.name) == wire.CONTROLLER_STATUS:
                values = {kv.key: kv.value for kv in status.values}
                return Event("diag", log_ns, values.get("state", ""), _time_ns(msg.header.stamp))
    return None


def _time_ns(t: Any) -> int:
    return int(t.sec) * _NS + int(t.nanosec)


# ---------------------------------------------------------------------------- timeline
@dataclass
class _Tick:
    t_ns: int
    published_log_ns: int | None = None  # first recorded publication of this tick
    command: np.ndarray | None = None
    output: np.ndarray | None = None
    state: str | None = None


@dataclass(frozen=True)
class _Input:
    kind: str  # inclination | joints
    t_ns: int  # the node's clock when it took the message
    log_ns: int
    value: Any


@dataclass
class _Timeline:
    """Inputs with the node's receive time, the ticks, and the recorded publications."""

    clock: str
    inputs: list[_Input]
    ticks: list[_Tick]
    unmatched: int


def _with_clock(events: Sequence[Event]) -> list[Event]:
    """The events with /clock; a bag without it gets it from the joint-state stamps.

    The rig stamps its joint states with the sim time it just published on /clock, so a
    /clock event just before each joint state is what the controller saw.
    """
    if any(e.kind == "clock" for e in events):
        return list(events)
    out: list[Event] = []
    for e in events:
        if e.kind == "joints" and e.stamp_ns:
            out.append(Event("clock", e.log_ns, e.stamp_ns))
        out.append(e)
    return out


def _detect_clock(events: Sequence[Event]) -> str:
    clocks = [e for e in _with_clock(events) if e.kind == "clock"]
    diags = [e for e in events if e.kind == "diag"]
    if not diags:
        return "sim" if any(e.kind == "clock" for e in events) else "wall"
    # The controller stamps its diagnostics with its own clock: sim time or the wall clock.
    near_wall = sum(
        abs(e.stamp_ns - e.log_ns) < abs(e.stamp_ns - _clock_at(clocks, e)) for e in diags
    )
    return "wall" if 2 * near_wall > len(diags) else "sim"


def _clock_at(clocks: Sequence[Event], event: Event) -> int:
    latest = 0
    for c in clocks:
        if c.log_ns > event.log_ns:
            break
        latest = c.value
    return latest


def _rcl_next(next_ns: int, now_ns: int, period_ns: int) -> int:
    """rcl_timer_call: the next call time after a call at now_ns (whole periods skipped)."""
    next_ns += period_ns
    if next_ns < now_ns:
        next_ns += (1 + (now_ns - next_ns - 1) // period_ns) * period_ns
    return next_ns


def _sim_timeline(events: Sequence[Event], period_ns: int) -> _Timeline:
    events = _with_clock(events)
    if not any(e.kind == "clock" for e in events):
        raise ReplayError("clock sim needs /clock or stamped /rig/joint_states (sim time)")
    now_ns, next_ns = 0, period_ns
    inputs: list[_Input] = []
    ticks: dict[int, _Tick] = {}
    pending: list[Event] = []  # recorded publications, matched once all ticks are known
    for e in events:
        if e.kind == "clock":
            now_ns = e.value
            if now_ns >= next_ns:
                ticks.setdefault(now_ns, _Tick(now_ns))
                next_ns = _rcl_next(next_ns, now_ns, period_ns)
        elif e.kind in ("inclination", "joints"):
            inputs.append(_Input(e.kind, now_ns, e.log_ns, e.value))
            if e.kind == "inclination":  # the node steps on every sample
                ticks.setdefault(now_ns, _Tick(now_ns))
        elif e.kind == "diag":
            pending.append(Event(e.kind, e.log_ns, e.value, e.stamp_ns))  # stamp = tick time
        else:
            pending.append(Event(e.kind, e.log_ns, e.value, now_ns))
    grid = sorted(ticks)
    unmatched = sum(not _attach(_latest(ticks, grid, e.stamp_ns), e) for e in pending)
    return _Timeline("sim", inputs, [ticks[t] for t in grid], unmatched)


def _wall_timeline(events: Sequence[Event], period_ns: int) -> _Timeline:
    inputs = [
        _Input(e.kind, e.log_ns, e.log_ns, e.value)
        for e in events
        if e.kind in ("inclination", "joints")
    ]
    if not inputs:
        return _Timeline("wall", [], [], 0)
    samples = [i.t_ns for i in inputs if i.kind == "inclination"]
    sample_ticks = {t: _Tick(t) for t in samples}
    late_ns = max(period_ns, _LATE_NS)

    def sample_before(when_ns: int) -> int | None:
        """The latest sample shortly before when_ns: its step may have published then."""
        i = bisect.bisect_right(samples, when_ns) - 1
        return samples[i] if i >= 0 and when_ns - samples[i] < late_ns else None

    def nearest_sample(when_ns: int) -> int | None:
        """The sample within near_ns of when_ns, either side: the step that reported."""
        i = bisect.bisect_left(samples, when_ns - near_ns)
        return samples[i] if i < len(samples) and abs(samples[i] - when_ns) < near_ns else None

    # A sample's step reports within a few ms of it (either side of the recorder's log time);
    # the other diagnostics stamps are the node's clock at timer ticks: the grid's phase.
    near_ns = min(_NEAR_NS, period_ns // 2)
    marks = []
    for e in events:
        if e.kind == "diag" and nearest_sample(e.stamp_ns) is None:
            marks.append(e.stamp_ns)
    phase_ns = _circular_median([m % period_ns for m in marks], period_ns) if marks else 0
    first, last = inputs[0].t_ns, max(e.log_ns for e in events)
    k0 = (first - phase_ns) // period_ns + 1
    ticks = {}
    for k in range(k0, (last - phase_ns) // period_ns + 1):
        t = k * period_ns + phase_ns
        ticks[t] = _Tick(t)
    # Decisions come from samples' steps: an output goes to the sample before it, and so
    # does a command logged within near_ns of that output (the node publishes the two
    # together; the recorder may log them a little apart, in either order). Any other
    # publication goes to the latest of the sample and the timer tick before it.
    decided = sorted(
        (e.log_ns, s)
        for e in events
        if e.kind == "output" and (s := sample_before(e.log_ns)) is not None
    )
    outputs_ns = [t for t, _ in decided]
    unmatched = 0
    stamps: dict[int, int] = {}
    for e in events:
        if e.kind not in ("command", "output", "diag"):
            continue
        when = e.stamp_ns if e.kind == "diag" else e.log_ns
        grid_ns = round((when - phase_ns) / period_ns) * period_ns + phase_ns
        s = sample_before(when)
        if e.kind == "command":
            i = bisect.bisect_left(outputs_ns, when - near_ns)
            if i < len(decided) and abs(outputs_ns[i] - when) < near_ns:
                s = decided[i][1]
            elif s is not None and grid_ns <= when and grid_ns > s:
                s = None  # the timer ticked after the sample: the tick's publication
        elif e.kind == "diag":
            s = nearest_sample(when)
        if s is not None:
            unmatched += not _attach(sample_ticks[s], e)
            continue
        # A wall timer fires a little after its grid point: the nearest one is its own.
        unmatched += not _attach(ticks.get(grid_ns), e)
        if e.kind == "diag":
            stamps.setdefault(grid_ns, e.stamp_ns)
    # The node read its clock at the tick: exactly the diagnostics stamp where there is one,
    # else just before its first publication; a tick that published nothing keeps its grid
    # point (the grid's phase is the mean of the stamps, so it includes the mean lateness).
    for grid_ns, tick in ticks.items():
        tick.t_ns = stamps.get(grid_ns, tick.published_log_ns or grid_ns)
    every = [*ticks.values(), *sample_ticks.values()]
    return _Timeline("wall", inputs, sorted(every, key=lambda t: t.t_ns), unmatched)


def _latest(ticks: dict[int, _Tick], grid: list[int], t_ns: int) -> _Tick | None:
    """The last tick at or before t_ns (a tick publishes after its clock reading)."""
    i = int(np.searchsorted(grid, t_ns, side="right")) - 1
    return ticks[grid[i]] if i >= 0 else None


def _circular_median(values: Sequence[int], period: int) -> int:
    angles = np.asarray(values, dtype=float) * (2 * math.pi / period)
    mean = math.atan2(float(np.mean(np.sin(angles))), float(np.mean(np.cos(angles))))
    return round((mean % (2 * math.pi)) * period / (2 * math.pi)) % period


def _attach(tick: _Tick | None, e: Event) -> bool:
    """Put a recorded publication on its tick; False if there is no such tick or slot."""
    if tick is None:
        return False
    if e.kind == "diag":
        tick.state = e.value  # the last report: of the tick's last step, as compared
        return True
    slot = "command" if e.kind == "command" else "output"
    if getattr(tick, slot) is not None:
        return False
    setattr(tick, slot, e.value)
    if tick.published_log_ns is None or e.log_ns < tick.published_log_ns:
        tick.published_log_ns = e.log_ns
    return True


def _schedule(timeline: _Timeline, joint_tie: str) -> Iterator[tuple[_Input | None, _Tick | None]]:
    """Inputs and ticks in the order the node took them (one of the pair is None).

    An input goes before a tick when the node's clock was earlier when it arrived, and a
    sample before the tick of its own time (the step it caused). A joint state at a tick's
    time goes by the tie convention, unless it was logged after the tick's publications.
    """
    ticks = timeline.ticks
    i = 0
    for inp in timeline.inputs:
        while i < len(ticks) and not _before(inp, ticks[i], joint_tie):
            yield None, ticks[i]
            i += 1
        yield inp, None
    for tick in ticks[i:]:
        yield None, tick


def _before(inp: _Input, tick: _Tick, joint_tie: str) -> bool:
    if inp.kind == "inclination":
        return inp.t_ns <= tick.t_ns
    if tick.published_log_ns is not None and inp.log_ns > tick.published_log_ns:
        return False  # published after the tick's own publications: taken after the tick
    if inp.t_ns != tick.t_ns:
        return inp.t_ns < tick.t_ns
    return joint_tie == "before"


# ---------------------------------------------------------------------------- tie inference
def _infer_joint_tie(timeline: _Timeline, config: PolicyConfig) -> str:
    """The convention under which (target - position) / step_fraction - u is one constant."""
    spreads = {}
    for tie in ("before", "after"):
        pos: np.ndarray | None = None
        offsets = []
        for inp, tick in _schedule(timeline, tie):
            if inp is not None:
                if inp.kind == "joints" and inp.value is not None:
                    pos = inp.value
            elif tick is not None and tick.command is not None and tick.output is not None:
                if pos is None or np.any(np.abs(tick.command) >= config.unit_stroke_m):
                    continue
                change_mm = (tick.command - pos) * 1e3
                offsets.append(tick.output[:2] * 1e3 - change_mm / config.step_fraction)
        spreads[tie] = float(np.ptp(offsets, axis=0).max()) if len(offsets) > 1 else 0.0
    # Equal spreads (units at rest at every tie): the choice cannot matter, keep "before".
    return "after" if spreads["after"] < spreads["before"] else "before"


# ---------------------------------------------------------------------------- replay
def replay_events(
    events: Sequence[Event], model: InverseModel, options: ReplayOptions | None = None
) -> ReplayResult:
    """Run a fresh policy with ``model`` over decoded events (see `read_events`)."""
    opts = options or ReplayOptions()
    _check_gaps(events, opts.max_gap_s)
    period_ns = round(_NS / opts.rate_hz)
    clock = _detect_clock(events) if opts.clock == "auto" else opts.clock
    timeline = (_sim_timeline if clock == "sim" else _wall_timeline)(events, period_ns)
    joint_tie = (
        _infer_joint_tie(timeline, opts.policy) if opts.joint_tie == "auto" else opts.joint_tie
    )
    policy = LevelingPolicy(model, opts.policy, period_s=1.0 / opts.rate_hz)
    keepalive = Keepalive(opts.command_keepalive_s)
    joint_pos: tuple[float, ...] | None = None
    joint_s = -math.inf
    joint_arrived = False
    steps: list[_Step] = []  # one per tick, the last step there deciding its state
    for inp, tick in _schedule(timeline, joint_tie):
        if inp is not None:
            if inp.kind == "inclination":
                policy.add_sample(inp.t_ns * 1e-9, inp.value)
                if steps and steps[-1].tick.t_ns == inp.t_ns:
                    # Its tick went first (a joint state was taken after it), so the
                    # sample's own step at the same time comes now, as in the node.
                    tick = steps[-1].tick
            elif inp.value is not None:
                joint_pos, joint_arrived = inp.value, True
            if tick is None:
                continue
        assert tick is not None
        now = tick.t_ns * 1e-9
        if joint_arrived:  # the node dates positions by its first step after them
            joint_s, joint_arrived = now, False
        fresh = now - joint_s <= opts.joint_timeout_s
        decision = policy.step(now, joint_pos if fresh else None)
        target_m = keepalive.command(now, decision.target_m)
        if decision.state is State.DISABLED:
            keepalive.release()  # as the node does: it lets go of the rig
        if not steps or steps[-1].tick is not tick:
            steps.append(_Step(tick, decision))
        steps[-1].add(decision, target_m, _output_m(decision))
    records = [r for r in map(_Step.record, steps) if r is not None]
    compared = sum(s.tick.state is not None for s in steps)
    agreeing = sum(s.tick.state == str(s.decision.state) for s in steps)
    return ReplayResult(
        records,
        _summarise(records, len(timeline.ticks), compared, agreeing, timeline, joint_tie),
    )


@dataclass
class _Step:
    """The replay's step or steps at one tick: the last decision, what they published."""

    tick: _Tick
    decision: Decision
    target_m: np.ndarray | None = None
    output_m: np.ndarray | None = None

    def add(self, decision: Decision, target_m: np.ndarray | None, out: np.ndarray | None) -> None:
        self.decision = decision
        self.target_m = self.target_m if target_m is None else target_m
        self.output_m = self.output_m if out is None else out

    def record(self) -> StepRecord | None:
        t = self.tick
        if all(v is None for v in (self.target_m, self.output_m, t.command, t.output)):
            return None
        return StepRecord(
            t.t_ns * 1e-9,
            str(self.decision.state),
            self.decision.reason,
            self.target_m,
            t.command,
            self.output_m,
            t.output,
            t.state,
        )


def _check_gaps(events: Sequence[Event], max_gap_s: float) -> None:
    """ReplayError at the first jump in log time longer than max_gap_s."""
    log_ns = np.sort(np.array([e.log_ns for e in events], dtype=np.int64))
    if log_ns.size < 2:
        return
    gaps_s = np.diff(log_ns) * 1e-9
    worst = int(np.argmax(gaps_s))
    if gaps_s[worst] > max_gap_s:
        raise ReplayError(
            f"log time jumps by {gaps_s[worst]:.1f} s after {(log_ns[worst] - log_ns[0]) * 1e-9:.1f} s "
            f"of the run (limit {max_gap_s:g} s: a bad timestamp, or a raise with --max-gap)"
        )


def replay_bag(
    bag_path: str | Path, model: InverseModel, options: ReplayOptions | None = None
) -> ReplayResult:
    """Read a bag and replay it with ``model`` (see the module docstring).

    Raises:
        BagError: The bag cannot be read.
        ReplayError: It lacks a topic the replay needs, or clock sim without /clock.
    """
    opts = options or ReplayOptions()
    return replay_events(read_events(bag_path, opts.topics), model, opts)


def _output_m(decision: Decision) -> np.ndarray | None:
    """/leveling/output exactly as the node builds it from a decision, m."""
    if decision.u_mm is None or decision.u_interval_mm is None:
        return None
    return wire.output_values_m(decision.u_mm, *decision.u_interval_mm)


def _max_diff_mm(a: np.ndarray | None, b: np.ndarray | None) -> float:
    if a is None or b is None or a.shape != b.shape:
        return math.nan
    return float(np.max(np.abs(a - b))) * 1e3


def _summarise(
    records: list[StepRecord],
    ticks: int,
    compared: int,
    agreeing: int,
    timeline: _Timeline,
    joint_tie: str,
) -> ReplaySummary:
    def count(attr: str) -> int:
        return sum(getattr(r, attr) is not None for r in records)

    cmd = [r.command_diff_mm for r in records if not math.isnan(r.command_diff_mm)]
    out = [r.output_diff_mm for r in records if not math.isnan(r.output_diff_mm)]
    return ReplaySummary(
        ticks=ticks,
        decisions=len(records),
        replay_commands=count("replay_target_m"),
        recorded_commands=count("recorded_target_m"),
        replay_outputs=count("replay_output_m"),
        recorded_outputs=count("recorded_output_m"),
        matched_commands=len(cmd),
        matched_outputs=len(out),
        max_command_diff_mm=max(cmd, default=0.0),
        max_output_diff_mm=max(out, default=0.0),
        states_compared=compared,
        states_agreeing=agreeing,
        unmatched_recorded=timeline.unmatched,
        clock=timeline.clock,
        joint_tie=joint_tie,
    )
