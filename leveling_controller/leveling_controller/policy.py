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
from collections import deque
from dataclasses import dataclass, fields, replace
from enum import StrEnum
from pathlib import Path
from typing import Protocol

import numpy as np

from leveling_common.validation import positive_finite
from t2fnn_core import IT2FNN, T1FNN, ModelFileError, load_model, paper_model

__all__ = [
    "DEFAULT_MODEL_PATH",
    "NETWORKS",
    "Decision",
    "InverseModel",
    "Keepalive",
    "LevelingPolicy",
    "MovingAverage",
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
    """What the policy needs from a network: deg (2,) in, mm (2,) out."""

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
    """Mean of the samples in (t - window, t]; warm once it has covered ``warmup_s``."""

    def __init__(self, window_s: float, warmup_s: float) -> None:
        self.window_s, self.warmup_s = window_s, warmup_s
        self._samples: deque[tuple[float, np.ndarray]] = deque()
        self._start_s = 0.0

    def clear(self) -> None:
        self._samples.clear()

    def add(self, t_s: float, theta_deg: np.ndarray) -> None:
        if self._samples and t_s < self._samples[-1][0]:
            self.clear()  # time went backwards (simulation reset): start over
        if not self._samples:
            self._start_s = t_s
        self._samples.append((t_s, theta_deg))
        while self._samples[0][0] <= t_s - self.window_s + 1e-9:
            self._samples.popleft()

    def warm(self, t_s: float) -> bool:
        return bool(self._samples) and t_s - self._start_s >= self.warmup_s - 1e-9

    def mean(self) -> np.ndarray:
        return np.mean([theta for _, theta in self._samples], axis=0)


class LevelingPolicy:
    """Inverse-model levelling with HOLD / LEVELING / LEVEL / FAULT / DISABLED states.

    Feed every angle sample to :meth:`add_sample` and call :meth:`step` at the control
    rate. Both take the caller's clock; nothing here reads a clock.
    """

    def __init__(
        self, model: InverseModel, config: PolicyConfig | None = None, enabled: bool = True
    ) -> None:
        self.model = model
        self.config = config or PolicyConfig()
        self._filter = MovingAverage(self.config.filter_window_s, self.config.warmup_s)
        # A levelled payload needs no change: a model's output at zero tilt is a bias that
        # would only move the equilibrium (the paper preset's is (-0.6, 0.2) mm, 0.08 deg).
        lower, upper = model.predict_interval(np.zeros(2))
        self.zero_output_mm = 0.5 * (np.asarray(lower, float) + np.asarray(upper, float))
        self.rejected_samples = 0
        self._state = State.HOLD if enabled else State.DISABLED
        self._reason = "waiting for angle samples" if enabled else "disabled at start-up"
        self._last_sample_s: float | None = None
        self._new_sample = False
        self._stop_pending = False  # send the current position once (stop where they are)

    def reconfigure(self, config: PolicyConfig) -> None:
        """New tuning from now on; the samples already averaged are kept."""
        self.config = config
        self._filter.window_s, self._filter.warmup_s = config.filter_window_s, config.warmup_s

    @property
    def state(self) -> State:
        return self._state

    @property
    def reason(self) -> str:
        return self._reason

    # ----------------------------------------------------------------- inputs
    def add_sample(self, t_s: float, theta_deg: object) -> bool:
        """Take one measured [theta_x, theta_y] in deg; returns whether it was used.

        A sample that is not two finite numbers is rejected (counted, not used). A sample
        beyond ``spike_limit_deg`` trips FAULT at once: no real tilt of this rig reads so.
        While FAULT is latched samples are ignored.
        """
        try:
            theta = np.asarray(theta_deg, dtype=float).reshape(2)
        except (TypeError, ValueError):
            theta = np.full(2, math.nan)
        if not (np.all(np.isfinite(theta)) and math.isfinite(t_s)):
            self.rejected_samples += 1
            return False
        if self._state is State.FAULT:
            return False
        limit = self.config.spike_limit_deg
        if np.max(np.abs(theta)) > limit:
            if self._state is not State.DISABLED:
                self._trip(f"angle sample {_fmt(theta)} deg beyond +-{limit:g} deg")
            return False
        self._filter.add(t_s, theta)
        self._last_sample_s = t_s
        self._new_sample = True
        return True

    def enable(self, on: bool) -> str:
        """Switch on (this also clears a latched FAULT) or off; returns what happened."""
        was = self._state
        if not on:
            if was is not State.DISABLED:
                self._stop(State.DISABLED, "disabled on request")
            return f"disabled (was {was})"
        if was is State.FAULT:
            self._set(State.HOLD, "re-enabled after FAULT: filling the angle filter")
        elif was is State.DISABLED:
            self._set(State.HOLD, "enabled: waiting for the angle filter")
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
        decision = self._decide(t_s, pos)
        self._new_sample = False
        if self._stop_pending and pos is not None:
            self._stop_pending = False
            return replace(decision, target_m=self._clip(pos)[0])
        return decision

    def _decide(self, t_s: float, pos: np.ndarray | None) -> Decision:
        cfg = self.config
        if self._state in (State.FAULT, State.DISABLED):
            return Decision(None, self._state, self._reason)
        last = self._last_sample_s
        if last is None:
            return self._hold("waiting for angle samples")
        if t_s - last > cfg.sample_timeout_s:
            self._filter.clear()
            return self._hold(f"no fresh angle sample for {t_s - last:.2f} s")
        if pos is None:
            return self._hold("no valid unit positions (joint states)")
        if not self._filter.warm(t_s):
            return self._hold("filling the angle filter")
        if not self._new_sample:
            return Decision(None, self._state, self._reason)
        theta = self._filter.mean()
        worst = float(np.max(np.abs(theta)))
        if worst > cfg.fault_limit_deg:
            self._trip(f"tilt {_fmt(theta)} deg outside +-{cfg.fault_limit_deg:g} deg")
            return Decision(None, self._state, self._reason, theta_filtered_deg=theta)
        if worst < cfg.level_enter_deg or (
            self._state is State.LEVEL and worst <= cfg.level_exit_deg
        ):
            self._set(State.LEVEL, f"level: tilt {_fmt(theta)} deg")
            return Decision(None, self._state, self._reason, theta_filtered_deg=theta)
        lower, upper = (np.asarray(e, dtype=float) for e in self.model.predict_interval(theta))
        u_mm = 0.5 * (lower + upper)
        change_mm = cfg.step_fraction * (u_mm - self.zero_output_mm)
        target, saturated = self._clip(pos + change_mm * 1e-3)
        why = f"tilt {_fmt(theta)} deg, network change {_fmt(u_mm, 1)} mm"
        self._set(State.LEVELING, why + (", target clipped to the stroke" if saturated else ""))
        return Decision(target, self._state, self._reason, u_mm, (lower, upper), theta, saturated)

    # ----------------------------------------------------------------- helpers
    def _hold(self, reason: str) -> Decision:
        if self._state is State.HOLD:
            self._reason = reason
        else:
            self._stop(State.HOLD, reason)
        return Decision(None, self._state, reason)

    def _trip(self, reason: str) -> None:
        self._filter.clear()
        self._stop(State.FAULT, reason + "; latched until re-enabled")

    def _stop(self, state: State, reason: str) -> None:
        self._set(state, reason)
        self._stop_pending = True

    def _set(self, state: State, reason: str) -> None:
        if state in (State.LEVELING, State.LEVEL):
            self._stop_pending = False
        self._state, self._reason = state, reason

    def _clip(self, target_m: np.ndarray) -> tuple[np.ndarray, bool]:
        stroke = self.config.unit_stroke_m
        clipped = np.clip(target_m, -stroke, stroke)
        return clipped, bool(np.any(clipped != target_m))


class Keepalive:
    """The commands to send: the policy's targets, and the last one again after a silence.

    The rig obeys one commander at a time and hands the command topic to another after its
    owner has been silent for a while; the policy sends nothing while LEVEL. So the last
    target is re-sent every ``period_s`` without one: the units are going there already.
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
    return pos if np.all(np.isfinite(pos)) else None


def _fmt(values: np.ndarray, digits: int = 2) -> str:
    return "(" + ", ".join(f"{v:+.{digits}f}" for v in values) + ")"
