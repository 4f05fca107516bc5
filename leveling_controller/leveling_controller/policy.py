"""The inverse-control policy and its safety state machine (pure: no ROS, no I/O).

The network is the paper's inverse model: from the measured angles it gives the position
change (mm) that levels the payload. Applying that change in full at every sample
limit-cycles, because the table rocks at about 2 Hz when the units start and stop and an
accelerometer inclinometer then reads about three times the true tilt. The policy
therefore

* averages the samples over ``filter_window_s`` (0.5 s: a moving average with a notch
  near the 1.7 to 2.2 Hz rocking frequencies of all payloads we simulate), and
* sets the target ``step_fraction`` of the network's change ahead of where the units are
  now. The lead shrinks with the tilt, so the units run at their speed limit while the
  tilt is large and brake as it vanishes; being relative to the measured position it
  cannot wind up. An under-correcting model only slows the final approach.

docs/controller.md gives the closed-loop numbers behind the defaults.

States: HOLD (no usable angle yet, stale data, or filter filling), LEVELING, LEVEL (inside
the band; no new targets until the tilt leaves the wider exit band), FAULT (tilt outside
the network's +-6 deg universe or an impossible sample: units stopped, latched until
re-enabled), DISABLED (switched off: units stopped).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields
from enum import IntEnum, StrEnum
from pathlib import Path
from typing import Protocol

import numpy as np

from leveling_common.validation import positive_finite
from t2fnn_core import IT2FNN, T1FNN, ModelFileError, load_model, paper_model

__all__ = [
    "DEFAULT_MODEL_PATH",
    "NETWORKS",
    "BatchDecision",
    "Decision",
    "DecisionLimit",
    "InverseModel",
    "Keepalive",
    "LevelingPolicy",
    "MovingAverage",
    "PolicyBatch",
    "PolicyConfig",
    "State",
    "check_model_gains",
    "load_inverse_model",
    "model_source",
]

NETWORKS = ("t2fnn", "t1fnn")
# A trained model shipped here becomes the default; until then the paper preset is.
DEFAULT_MODEL_PATH = Path(__file__).with_name("models") / "t2fnn_trained.json"


class InverseModel(Protocol):
    """What the policy needs from a network: deg (2,) in, mm (2,) out; a batch of several
    policies also passes (N, 2) and expects (N, 2) (every t2fnn_core network does)."""

    def predict(self, theta_deg: object) -> np.ndarray: ...

    def predict_interval(self, theta_deg: object) -> tuple[np.ndarray, np.ndarray]: ...


class State(StrEnum):
    """Controller state, as published in /diagnostics."""

    HOLD = "HOLD"
    LEVELING = "LEVELING"
    LEVEL = "LEVEL"
    FAULT = "FAULT"
    DISABLED = "DISABLED"


@dataclass(frozen=True)
class PolicyConfig:
    """Tuning and limits; angles in deg, positions in m, times in s."""

    step_fraction: float = 0.1
    filter_window_s: float = 0.5
    warmup_s: float = 0.25
    level_enter_deg: float = 0.05
    level_exit_deg: float = 0.2
    fault_limit_deg: float = 6.0
    spike_limit_deg: float = 9.0
    sample_timeout_s: float = 0.5
    unit_stroke_m: float = 0.15

    def __post_init__(self) -> None:
        positive_finite(self, *(f.name for f in fields(self)))
        if self.warmup_s > self.filter_window_s:
            raise ValueError(
                f"warmup_s ({self.warmup_s}) must not exceed filter_window_s "
                f"({self.filter_window_s})"
            )
        if self.step_fraction > 1.0:
            raise ValueError(f"step_fraction must be in (0, 1], got {self.step_fraction}")
        if self.level_enter_deg > self.level_exit_deg:
            raise ValueError(
                f"level_enter_deg ({self.level_enter_deg}) must not exceed "
                f"level_exit_deg ({self.level_exit_deg})"
            )
        if not self.level_exit_deg < self.fault_limit_deg <= self.spike_limit_deg:
            raise ValueError(
                "need level_exit_deg < fault_limit_deg <= spike_limit_deg, got "
                f"{self.level_exit_deg}, {self.fault_limit_deg}, {self.spike_limit_deg}"
            )


@dataclass(frozen=True)
class Decision:
    """One control step's outcome.

    Attributes:
        target_m: absolute targets [unit_x, unit_y] in m to send now, or None (keep the
            current ones).
        state: state after this step.
        reason: why, for people.
        u_mm: the network's full change [u_x, u_y] in mm when it was evaluated, else None.
        u_interval_mm: its type-reduced interval (lower (2,), upper (2,)) in mm, else None.
        theta_filtered_deg: the averaged angles the decision used, else None.
        saturated: a target was clipped to the stroke.
    """

    target_m: np.ndarray | None
    state: State
    reason: str
    u_mm: np.ndarray | None = None
    u_interval_mm: tuple[np.ndarray, np.ndarray] | None = None
    theta_filtered_deg: np.ndarray | None = None
    saturated: bool = False


class MovingAverage:
    """N moving averages as arrays: row i is the mean of its samples in (t - window_s[i], t]
    of its newest sample t, and is warm once it has covered warmup_s[i] since it was empty.

    ``window_s`` and ``warmup_s`` (N,) may be replaced at any time (a new tuning keeps the
    samples). Rows never depend on one another.
    """

    _SLOTS = 16  # samples each row holds before the arrays grow

    def __init__(self, window_s: np.ndarray, warmup_s: np.ndarray) -> None:
        n = len(window_s)
        self.window_s, self.warmup_s = window_s, warmup_s
        self._times = np.full((n, self._SLOTS), -math.inf)
        self._values = np.zeros((n, self._SLOTS, 2))
        self._newest_s = np.full(n, -math.inf)
        self._start_s = np.zeros(n)
        self._filled = np.zeros(n, dtype=bool)

    def clear(self, rows: np.ndarray) -> None:
        """Empty the rows of the mask ``rows`` (N,)."""
        if not rows.any():
            return
        self._times[rows] = -math.inf
        self._filled[rows] = False

    def add(self, rows: np.ndarray, t_s: float, theta_deg: np.ndarray) -> None:
        """Append sample theta_deg[i] (N, 2) at t_s to every row i of the mask ``rows``."""
        back = rows & self._filled & (t_s < self._newest_s)
        self.clear(back)  # time went backwards (simulation reset): start over
        self._start_s = np.where(rows & ~self._filled, t_s, self._start_s)
        idx = np.flatnonzero(rows)
        slot = np.argmin(self._times[idx], axis=1)  # oldest (or an empty) slot
        if np.any(self._times[idx, slot] > t_s - self.window_s[idx] + 1e-9):
            grow = np.full(self._times.shape, -math.inf)  # all slots in use
            self._times = np.concatenate([self._times, grow], axis=1)
            self._values = np.concatenate([self._values, np.zeros((*grow.shape, 2))], axis=1)
            slot = np.argmin(self._times[idx], axis=1)
        self._times[idx, slot] = t_s
        self._values[idx, slot] = theta_deg[idx]
        self._newest_s[idx] = t_s
        self._filled[idx] = True

    def warm(self, t_s: float) -> np.ndarray:
        """Rows (N,) that hold samples and have covered their warm-up by t_s."""
        warm: np.ndarray = self._filled & (t_s - self._start_s >= self.warmup_s - 1e-9)
        return warm

    def mean(self) -> np.ndarray:
        """The means (N, 2) of the samples within each row's window of its newest one."""
        inside = self._times > (self._newest_s - self.window_s)[:, None] + 1e-9
        total = np.sum(np.where(inside[..., None], self._values, 0.0), axis=1)
        mean_deg: np.ndarray = total / np.maximum(np.sum(inside, axis=1), 1)[:, None]
        return mean_deg


class DecisionLimit:
    """When each of N rows may decide: one decision per ``period_s`` on average and at
    least half a period apart. Each decision moves the row's next allowed time on by a
    period, and to at least half a period after it, so a sensor at about the control rate
    is followed through its jitter and a faster one is averaged, not followed. Time going
    back (a simulation reset) lifts the limit."""

    def __init__(self, n: int, period_s: float) -> None:
        self.period_s = period_s
        self._allowed_s = np.full(n, -math.inf)  # a row's next decision from then on
        self._decided_s = np.full(n, -math.inf)  # its last decision

    def due(self, t_s: float) -> np.ndarray:
        """Rows (N,) that may decide at t_s."""
        due: np.ndarray = (t_s >= self._allowed_s - 1e-9) | (t_s < self._decided_s)
        return due

    def decided(self, t_s: float, rows: np.ndarray) -> None:
        """The rows of the mask ``rows`` decided at t_s."""
        since = np.where(t_s < self._decided_s, -math.inf, self._allowed_s) + self.period_s
        allowed = np.maximum(since, t_s + 0.5 * self.period_s)
        self._allowed_s = np.where(rows, allowed, self._allowed_s)
        self._decided_s = np.where(rows, t_s, self._decided_s)


class Reason(IntEnum):
    """Why a policy row is in its state; `LevelingPolicy` words it for people."""

    NONE = 0
    WAITING = 1
    STALE = 2
    NO_POSITIONS = 3
    FILLING = 4
    TILT_FAULT = 5
    SPIKE_FAULT = 6
    LEVEL = 7
    LEVELING = 8
    DISABLED = 9
    DISABLED_AT_START = 10
    REENABLED = 11
    ENABLED = 12


# Row states as small integers (index into STATES), so N policies step as arrays.
STATES = (State.HOLD, State.LEVELING, State.LEVEL, State.FAULT, State.DISABLED)
_HOLD, _LEVELING, _LEVEL, _FAULT, _DISABLED = range(5)
_CONFIG_FIELDS = tuple(f.name for f in fields(PolicyConfig))


@dataclass(frozen=True)
class BatchDecision:
    """One control step of N policies (row i for policy i); NaN where a value is absent.

    target_m (N, 2): targets to send now (NaN: keep the current ones); state (N,) index
    into STATES; u_mm, lower_mm, upper_mm (N, 2): the network's change and its interval
    where evaluated; theta_filtered_deg (N, 2); saturated (N,); reason_set (N,): the row's
    reason changed or was restated in this step.
    """

    target_m: np.ndarray
    state: np.ndarray
    u_mm: np.ndarray
    lower_mm: np.ndarray
    upper_mm: np.ndarray
    theta_filtered_deg: np.ndarray
    saturated: np.ndarray
    reason_set: np.ndarray


class PolicyBatch:
    """N inverse-model policies with their moving averages and state machines, as arrays.

    Row i runs ``models[model_index[i]]`` with ``configs[i]``; rows never depend on one
    another. The logic is :class:`LevelingPolicy`'s (which is this class with N = 1).

    A row decides on a new sample in the step right after it, so the caller steps on every
    sample's arrival for the least latency, and on a timer at ``period_s`` for the rest
    (stale samples, stops); a step without a new sample decides nothing, so a timer step
    and a sample's step at the same time decide the same in either order. Decisions are
    rate-limited by a :class:`DecisionLimit` of ``period_s``.
    """

    # One (N,) array per PolicyConfig field, set by reconfigure.
    _step_fraction: np.ndarray
    _filter_window_s: np.ndarray
    _warmup_s: np.ndarray
    _level_enter_deg: np.ndarray
    _level_exit_deg: np.ndarray
    _fault_limit_deg: np.ndarray
    _spike_limit_deg: np.ndarray
    _sample_timeout_s: np.ndarray
    _unit_stroke_m: np.ndarray

    def __init__(
        self,
        models: Sequence[InverseModel],
        configs: Sequence[PolicyConfig],
        model_index: Sequence[int] | None = None,
        enabled: bool = True,
        period_s: float = 0.0,
    ) -> None:
        n = len(configs)
        self.models = list(models)
        self.model_index = (
            np.zeros(n, dtype=int) if model_index is None else np.asarray(model_index)
        )
        zero = []
        for m in self.models:
            # A levelled payload needs no change: a model's output at zero tilt is a bias
            # that would only move the equilibrium (the paper preset's is (-0.6, 0.2) mm).
            lower, upper = m.predict_interval(np.zeros(2))
            zero.append(0.5 * (np.asarray(lower, float) + np.asarray(upper, float)))
        self.zero_output_mm = np.array(zero)[self.model_index]
        self._average = MovingAverage(np.zeros(n), np.zeros(n))  # tuned by reconfigure
        self.reconfigure(configs)
        self.state = np.full(n, _HOLD if enabled else _DISABLED)
        self.reason = np.full(n, int(Reason.WAITING if enabled else Reason.DISABLED_AT_START))
        self.rejected_samples = np.zeros(n, dtype=np.int64)
        self.last_sample_s = np.full(n, math.nan)
        self._new_sample = np.zeros(n, dtype=bool)
        self._stop_pending = np.zeros(n, dtype=bool)  # send the current position once
        self._reason_set = np.zeros(n, dtype=bool)
        self._limit = DecisionLimit(n, period_s)
        self._all = np.ones(n, dtype=bool)
        # What a step that decides nothing returns, made once (read-only: shared by steps).
        self._nan2 = np.full((n, 2), math.nan)
        self._none = np.zeros(n, dtype=bool)
        self._nan2.flags.writeable = self._none.flags.writeable = False
        self.spike_deg = np.full((n, 2), math.nan)  # the sample that tripped a spike FAULT

    @property
    def n(self) -> int:
        return len(self.model_index)

    def reconfigure(self, configs: Sequence[PolicyConfig]) -> None:
        """New tuning from now on; the samples already averaged are kept."""
        self.configs = list(configs)
        for name in _CONFIG_FIELDS:
            setattr(self, f"_{name}", np.array([getattr(c, name) for c in configs], float))
        self._average.window_s, self._average.warmup_s = self._filter_window_s, self._warmup_s

    def filtered_deg(self) -> np.ndarray:
        """The averages (N, 2) of the samples within each row's window of its newest one."""
        return self._average.mean()

    # ----------------------------------------------------------------- inputs
    def add_samples(self, t_s: float, theta_deg: np.ndarray, present: np.ndarray) -> np.ndarray:
        """Take measured [theta_x, theta_y] (N, 2) in deg where ``present``; returns used (N,).

        A sample that is not two finite numbers is rejected (counted). A sample beyond
        ``spike_limit_deg`` trips FAULT at once. While FAULT is latched samples are ignored.
        """
        # Few array operations, and branches for the rare cases: at N = 1 (the node, 20 Hz)
        # each costs more than its arithmetic.
        finite = present & np.isfinite(theta_deg).all(axis=1)
        if not math.isfinite(t_s):
            finite = np.zeros_like(finite)
        self.rejected_samples += present & ~finite
        open_ = finite & (self.state != _FAULT)
        # Rows not open may hold anything (NaN: no comparison holds); open_ masks them.
        spike = open_ & (np.abs(theta_deg).max(axis=1) > self._spike_limit_deg)
        use: np.ndarray = open_
        if spike.any():
            trip = spike & (self.state != _DISABLED)
            if trip.any():
                self.spike_deg = np.where(trip[:, None], theta_deg, self.spike_deg)
                self._trip(trip, Reason.SPIKE_FAULT)
            use = open_ & ~spike
        if use.any():
            self._average.add(use, t_s, theta_deg)
            self.last_sample_s = np.where(use, t_s, self.last_sample_s)
            self._new_sample |= use
        return use

    def enable(self, rows: np.ndarray, on: bool) -> None:
        """Switch rows on (this also clears a latched FAULT) or off."""
        if not on:
            self._stop(rows & (self.state != _DISABLED), _DISABLED, Reason.DISABLED)
            return
        self._set(rows & (self.state == _FAULT), _HOLD, Reason.REENABLED)
        self._set(rows & (self.state == _DISABLED), _HOLD, Reason.ENABLED)

    # ----------------------------------------------------------------- control step
    def step(
        self,
        t_s: float,
        unit_pos_m: np.ndarray,
        pos_ok: np.ndarray,
        rows: np.ndarray | None = None,
    ) -> BatchDecision:
        """One control step at time t_s with the measured unit positions (N, 2) in m, of the
        rows of the mask ``rows`` (N,) (default all; the others are left as they are).

        On entering HOLD, FAULT or DISABLED a row stops its units where they are (target =
        current position), as soon as its positions are known (``pos_ok``).
        """
        n, nan2 = self.n, self._nan2
        stepped = self._all if rows is None else rows
        self._reason_set = self._none  # _set makes a new array: a decision keeps its own
        live = stepped & (self.state < _FAULT)  # HOLD, LEVELING or LEVEL
        age_s = t_s - self.last_sample_s  # NaN: no sample yet (no comparison holds)
        timely = live & (age_s <= self._sample_timeout_s)
        placed = timely & pos_ok
        rest = placed & self._average.warm(t_s)
        if (live & ~rest).any():  # some row holds; the order of the reasons matters
            stale = live & (age_s > self._sample_timeout_s)
            self._average.clear(stale)
            for held, why in (
                (live & np.isnan(age_s), Reason.WAITING),
                (stale, Reason.STALE),
                (timely & ~pos_ok, Reason.NO_POSITIONS),
                (placed & ~rest, Reason.FILLING),
            ):
                self._hold(held, why)
        fresh = rest & self._new_sample
        self._new_sample &= ~stepped  # used now or never: a later sample brings a newer mean
        if fresh.any():
            fresh &= self._limit.due(t_s)
        if not fresh.any():  # nothing to decide: at most a pending stop
            return self._finish(
                stepped, unit_pos_m, pos_ok, nan2, nan2, nan2, nan2, nan2, self._none
            )
        self._limit.decided(t_s, fresh)
        target = np.full((n, 2), math.nan)
        theta = np.where(fresh[:, None], self.filtered_deg(), math.nan)
        worst = np.max(np.abs(np.where(fresh[:, None], theta, 0.0)), axis=1)
        fault = fresh & (worst > self._fault_limit_deg)
        self._trip(fault, Reason.TILT_FAULT)
        level = (
            fresh
            & ~fault
            & (
                (worst < self._level_enter_deg)
                | ((self.state == _LEVEL) & (worst <= self._level_exit_deg))
            )
        )
        self._set(level, _LEVEL, Reason.LEVEL)
        act = fresh & ~fault & ~level
        u_mm, lower, upper = nan2, nan2, nan2
        saturated = np.zeros(n, dtype=bool)
        if act.any():
            lower, upper = self._evaluate(act, theta)
            u_mm = 0.5 * (lower + upper)
            change_mm = self._step_fraction[:, None] * (u_mm - self.zero_output_mm)
            wanted = unit_pos_m + change_mm * 1e-3
            clipped = self._clip(wanted)
            saturated = act & np.any(clipped != wanted, axis=1)
            target = np.where(act[:, None], clipped, math.nan)
            self._set(act, _LEVELING, Reason.LEVELING)
        return self._finish(
            stepped, unit_pos_m, pos_ok, target, u_mm, lower, upper, theta, saturated
        )

    def _finish(
        self,
        stepped: np.ndarray,
        unit_pos_m: np.ndarray,
        pos_ok: np.ndarray,
        target: np.ndarray,
        u_mm: np.ndarray,
        lower: np.ndarray,
        upper: np.ndarray,
        theta: np.ndarray,
        saturated: np.ndarray,
    ) -> BatchDecision:
        stop = self._stop_pending & pos_ok & stepped
        if stop.any():
            self._stop_pending &= ~stop
            target = np.where(stop[:, None], self._clip(unit_pos_m), target)
        return BatchDecision(
            target, self.state.copy(), u_mm, lower, upper, theta, saturated, self._reason_set
        )

    def _evaluate(self, rows: np.ndarray, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The networks' intervals (N, 2) at the rows' averaged angles (NaN elsewhere)."""
        lower, upper = (np.full((self.n, 2), math.nan) for _ in range(2))
        one_model = len(self.models) == 1  # the node's case: no row needs sorting out
        for m in range(len(self.models)):
            idx = np.flatnonzero(rows if one_model else rows & (self.model_index == m))
            if not len(idx):
                continue
            # One row goes in as (2,): the InverseModel protocol's single sample.
            x = theta[idx[0]] if len(idx) == 1 else theta[idx]
            lo, up = self.models[m].predict_interval(x)
            lower[idx] = np.asarray(lo, float).reshape(-1, 2)
            upper[idx] = np.asarray(up, float).reshape(-1, 2)
        return lower, upper

    # ----------------------------------------------------------------- helpers
    def _hold(self, rows: np.ndarray, why: Reason) -> None:
        if not rows.any():
            return
        entering = rows & (self.state != _HOLD)
        self._stop(entering, _HOLD, why)
        self._set(rows & ~entering, _HOLD, why)

    def _trip(self, rows: np.ndarray, why: Reason) -> None:
        if rows.any():
            self._average.clear(rows)
            self._stop(rows, _FAULT, why)

    def _stop(self, rows: np.ndarray, state: int, why: Reason) -> None:
        self._set(rows, state, why)
        self._stop_pending |= rows

    def _set(self, rows: np.ndarray, state: int, why: Reason) -> None:
        if not rows.any():
            return
        if state in (_LEVELING, _LEVEL):
            self._stop_pending &= ~rows
        self.state[rows] = state
        self.reason[rows] = why
        self._reason_set = self._reason_set | rows

    def _clip(self, target_m: np.ndarray) -> np.ndarray:
        stroke = self._unit_stroke_m[:, None]
        clipped: np.ndarray = np.minimum(np.maximum(target_m, -stroke), stroke)
        return clipped


class LevelingPolicy:
    """Inverse-model levelling with HOLD / LEVELING / LEVEL / FAULT / DISABLED states.

    Feed every angle sample to :meth:`add_sample` and call :meth:`step` after it, and on a
    timer at the control period ``period_s``: a new sample is decided on at once, at most
    one per period on average (see :class:`PolicyBatch`). Both take the caller's clock; nothing
    here reads a clock. The logic is one row of a :class:`PolicyBatch`; this class adds the
    checks of single inputs and the words.
    """

    def __init__(
        self,
        model: InverseModel,
        config: PolicyConfig | None = None,
        enabled: bool = True,
        period_s: float = 0.0,
    ) -> None:
        self.model = model
        self.config = config or PolicyConfig()
        self._batch = PolicyBatch([model], [self.config], enabled=enabled, period_s=period_s)
        self.zero_output_mm = self._batch.zero_output_mm[0].copy()
        self._reason = "waiting for angle samples" if enabled else "disabled at start-up"
        self._one = np.ones(1, dtype=bool)

    def reconfigure(self, config: PolicyConfig) -> None:
        """New tuning from now on; the samples already averaged are kept."""
        self.config = config
        self._batch.reconfigure([config])

    @property
    def state(self) -> State:
        return STATES[int(self._batch.state[0])]

    @property
    def reason(self) -> str:
        return self._reason

    @property
    def rejected_samples(self) -> int:
        return int(self._batch.rejected_samples[0])

    # ----------------------------------------------------------------- inputs
    def add_sample(self, t_s: float, theta_deg: object) -> bool:
        """Take one measured [theta_x, theta_y] in deg; returns whether it was used.

        A sample that is not two finite numbers is rejected (counted, not used). A sample
        beyond ``spike_limit_deg`` trips FAULT at once: no real tilt of this rig reads so.
        While FAULT is latched samples are ignored.
        """
        try:
            theta = np.asarray(theta_deg, dtype=float).reshape(1, 2)
        except (TypeError, ValueError):
            theta = np.full((1, 2), math.nan)
        b = self._batch
        before = b.state[0]
        used = bool(b.add_samples(float(t_s), theta, self._one)[0])
        if b.state[0] == _FAULT and before != _FAULT:
            limit = self.config.spike_limit_deg
            self._reason = (
                f"angle sample {_fmt(b.spike_deg[0])} deg beyond +-{limit:g} deg"
                "; latched until re-enabled"
            )
        return used

    def enable(self, on: bool) -> str:
        """Switch on (this also clears a latched FAULT) or off; returns what happened."""
        was = self.state
        self._batch.enable(self._one, on)
        if not on:
            if was is not State.DISABLED:
                self._reason = "disabled on request"
            return f"disabled (was {was})"
        if was is State.FAULT:
            self._reason = "re-enabled after FAULT: filling the angle filter"
        elif was is State.DISABLED:
            self._reason = "enabled: waiting for the angle filter"
        else:
            return f"already enabled ({was})"
        return f"enabled (was {was})"

    # ----------------------------------------------------------------- control step
    def step(self, t_s: float, unit_pos_m: object) -> Decision:
        """One control step at time t_s with the measured unit positions [x, y] in m.

        On entering HOLD, FAULT or DISABLED the decision stops the units where they are
        (target = current position), as soon as the positions are known.
        """
        pos = _positions(unit_pos_m)
        b = self._batch
        if pos is None:
            d = b.step(t_s, np.zeros((1, 2)), ~self._one)
        else:
            d = b.step(t_s, pos.reshape(1, 2), self._one)
        theta = None if math.isnan(d.theta_filtered_deg[0, 0]) else d.theta_filtered_deg[0]
        u_mm = None if math.isnan(d.u_mm[0, 0]) else d.u_mm[0]
        if d.reason_set[0]:
            self._reason = self._words(Reason(int(b.reason[0])), t_s, theta, u_mm, d)
        target = None if math.isnan(d.target_m[0, 0]) else d.target_m[0]
        interval = None if u_mm is None else (d.lower_mm[0], d.upper_mm[0])
        return Decision(
            target, self.state, self._reason, u_mm, interval, theta, bool(d.saturated[0])
        )

    def _words(
        self,
        why: Reason,
        t_s: float,
        theta: np.ndarray | None,
        u_mm: np.ndarray | None,
        d: BatchDecision,
    ) -> str:
        cfg = self.config
        if why is Reason.STALE:
            return f"no fresh angle sample for {t_s - self._last_s:.2f} s"
        # The ignores below: these reasons are set only in a step that filtered the tilt
        # (and, for LEVELING, evaluated the network), so theta and u_mm are not None there.
        if why is Reason.TILT_FAULT:
            return (
                f"tilt {_fmt(theta)} deg outside +-{cfg.fault_limit_deg:g} deg"  # type: ignore[arg-type]
                "; latched until re-enabled"
            )
        if why is Reason.LEVEL:
            return f"level: tilt {_fmt(theta)} deg"  # type: ignore[arg-type]
        if why is Reason.LEVELING:
            clipped = ", target clipped to the stroke" if d.saturated[0] else ""
            return f"tilt {_fmt(theta)} deg, network change {_fmt(u_mm, 1)} mm{clipped}"  # type: ignore[arg-type]
        return _HOLD_WORDS[why]

    @property
    def _last_s(self) -> float:
        return float(self._batch.last_sample_s[0])


_HOLD_WORDS = {
    Reason.WAITING: "waiting for angle samples",
    Reason.NO_POSITIONS: "no valid unit positions (joint states)",
    Reason.FILLING: "filling the angle filter",
}


class Keepalive:
    """The commands to send: the policy's targets, and the last one again after a silence.

    The rig obeys one commander at a time and hands the command topic to another after its
    owner has been silent for a while; the policy sends nothing while LEVEL. So the last
    target is re-sent every ``period_s`` without one: the units are going there already.
    Disabled, the controller lets go (``release``): it sends its stop, then an empty command,
    then nothing, so an operator can command the rig. In FAULT it keeps re-sending the
    stop: the units stay where they are until someone disables or re-enables it.
    """

    def __init__(self, period_s: float) -> None:
        self.period_s = period_s
        self.last_target_m: np.ndarray | None = None
        self._sent_s = -math.inf

    def command(self, t_s: float, target_m: np.ndarray | None) -> np.ndarray | None:
        """What to send at ``t_s`` given the decision's target (None: nothing)."""
        if target_m is None:
            if self.last_target_m is None or t_s - self._sent_s < self.period_s:
                return None
            target_m = self.last_target_m
        self.last_target_m, self._sent_s = target_m, t_s
        return target_m

    def release(self) -> bool:
        """Stop re-sending (disabled: the rig is handed over); True if a target was held."""
        held = self.last_target_m is not None
        self.last_target_m = None
        return held


def load_inverse_model(model_path: str | Path | None, network: str) -> InverseModel:
    """The network to run: ``network`` t2fnn or t1fnn from ``model_path``.

    An empty path means the shipped trained model if there is one, else the paper preset.
    t1fnn from an IT2FNN file is its T1 counterpart (``to_t1``), as in the paper.

    Raises:
        ModelFileError: unreadable or invalid file, or a T1FNN file asked to run as t2fnn.
        ValueError: unknown network name.
    """
    if network not in NETWORKS:
        raise ValueError(f"network must be one of {', '.join(NETWORKS)}, got {network!r}")
    if model_path:
        model: IT2FNN | T1FNN = load_model(model_path)
    elif DEFAULT_MODEL_PATH.exists():
        model = load_model(DEFAULT_MODEL_PATH)
    else:
        model = paper_model()
    if isinstance(model, T1FNN):
        if network == "t2fnn":
            raise ModelFileError(
                f"{model_path}: kind is 't1fnn'; network t2fnn needs an 'it2fnn' model file"
            )
        return model
    return model.to_t1() if network == "t1fnn" else model


def check_model_gains(
    model: InverseModel, max_gain_mm_per_deg: float, universe_deg: float = 6.0, points: int = 25
) -> float:
    """Refuse a model whose output is implausible for the rig; returns its largest gain.

    The gain is the largest change of the crisp output from its value at zero tilt, per deg
    of the larger angle, over a ``points`` x ``points`` grid of the +-``universe_deg``
    universe. A model with weights a million times too large is valid as a file but would
    swing the units from one end of their stroke to the other; the trained and paper models
    have gains of 13 to 16 mm/deg.

    Raises:
        ValueError: an output that is not finite, or a gain above ``max_gain_mm_per_deg``.
    """
    axis = np.linspace(-universe_deg, universe_deg, points)
    grid = np.array([(a, b) for a in axis for b in axis if a or b])
    lower, upper = (np.asarray(e, dtype=float) for e in model.predict_interval(grid))
    lower0, upper0 = (np.asarray(e, dtype=float) for e in model.predict_interval(np.zeros(2)))
    u_mm, u0_mm = 0.5 * (lower + upper), 0.5 * (lower0 + upper0)
    if not (np.all(np.isfinite(u_mm)) and np.all(np.isfinite(u0_mm))):
        raise ValueError("the model's output is not finite inside its universe")
    gain = float(np.max(np.abs(u_mm - u0_mm).max(axis=1) / np.abs(grid).max(axis=1)))
    if gain > max_gain_mm_per_deg:
        raise ValueError(
            f"implausible model: it changes the units by up to {gain:.4g} mm per deg of tilt, "
            f"more than max_model_gain_mm_per_deg = {max_gain_mm_per_deg:g}"
        )
    return gain


def model_source(model_path: str | Path | None) -> str:
    """Where :func:`load_inverse_model` takes the model from, for logs and diagnostics."""
    if model_path:
        return str(model_path)
    return str(DEFAULT_MODEL_PATH) if DEFAULT_MODEL_PATH.exists() else "paper preset"


def _positions(unit_pos_m: object) -> np.ndarray | None:
    if unit_pos_m is None:
        return None
    try:
        pos = np.asarray(unit_pos_m, dtype=float).reshape(2)
    except (TypeError, ValueError):
        return None
    return pos if math.isfinite(pos[0]) and math.isfinite(pos[1]) else None


def _fmt(values: np.ndarray, digits: int = 2) -> str:
    return "(" + ", ".join(f"{v:+.{digits}f}" for v in values) + ")"
