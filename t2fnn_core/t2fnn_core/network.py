"""The interval type-2 fuzzy neural network of Section 2.2 and its type-1 counterpart.

Layers: singleton fuzzifier -> Gaussian memberships (eqs 3-4) -> rule firing intervals with
the product (or minimum) t-norm (eqs 5-7) -> centre-of-sets type reduction (eqs 8-10) and the
average of the interval ends (eq 11). Rules form the full grid of the input sets; rule k has
input d in set ``rule_sets[k, d]``, with k running fastest over the last input
(np.ravel_multi_index order): for the paper's two inputs, rule (i, j) has theta_x in set i
and theta_y in set j.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, Literal, Self

import numpy as np

from .fuzzy_sets import InputSets
from .type_reduction import SwitchKernel

TNorm = Literal["product", "minimum"]
# Every point of a universe lies within this many lower sigmas of some set centre, so some rule
# fires at least exp(-50 * n_inputs) at its lower bound; with at most MAX_INPUTS inputs that is
# above 1e-304, a normal float: no firing sum underflows to zero and no ratio becomes 0/0.
MAX_REACH_SIGMAS = 10.0
MAX_INPUTS = 14
_CHUNK = 4096  # inputs per block: per-call cost amortised, running sums still in cache


def as_input_batch(theta_deg: object, n_inputs: int) -> tuple[np.ndarray, bool]:
    """Validate inputs: (n_inputs,) or (N, n_inputs) finite degrees -> (N, n_inputs), single?"""
    theta = np.asarray(theta_deg, dtype=float)
    single = theta.ndim == 1
    if theta.ndim not in (1, 2) or theta.shape[-1] != n_inputs:
        raise ValueError(
            f"theta_deg must have shape ({n_inputs},) or (N, {n_inputs}), got {theta.shape}"
        )
    if not np.isfinite(theta).all():
        bad = np.flatnonzero(~np.isfinite(theta.reshape(-1, n_inputs)).all(axis=1))
        raise ValueError(
            f"theta_deg has non-finite values (NaN or inf) in rows {bad[:10].tolist()}"
        )
    return theta.reshape(-1, n_inputs), single


@dataclass(frozen=True, eq=False)
class RuleGrid:
    """The rule base over a grid of input partitions and its firing computation."""

    inputs: tuple[InputSets, ...]
    tnorm: TNorm = "product"

    def __post_init__(self) -> None:
        if not 1 <= len(self.inputs) <= MAX_INPUTS:
            raise ValueError(f"a rule base needs 1 to {MAX_INPUTS} inputs, got {len(self.inputs)}")
        if self.tnorm not in ("product", "minimum"):
            raise ValueError(f"tnorm must be 'product' or 'minimum', got {self.tnorm!r}")
        object.__setattr__(self, "inputs", tuple(self.inputs))
        for sets in self.inputs:
            reach = _max_reach(sets)
            if reach > MAX_REACH_SIGMAS:
                raise ValueError(
                    f"input {sets.name!r}: a point of the universe lies {reach:.1f} lower sigmas "
                    f"from every set centre (at most {MAX_REACH_SIGMAS} allowed): the sets do "
                    "not cover the universe"
                )

    @cached_property
    def shape(self) -> tuple[int, ...]:
        return tuple(sets.n_sets for sets in self.inputs)

    @cached_property
    def rule_sets(self) -> np.ndarray:
        """(M, n_inputs): the set index of each input in each rule."""
        return np.indices(self.shape).reshape(len(self.shape), -1).T

    @cached_property
    def n_rules(self) -> int:
        return int(np.prod(self.shape))

    @cached_property
    def _flat(self) -> tuple[np.ndarray, ...]:
        """Sets of all inputs side by side: owning input, centre, and global set index per rule."""
        owner = np.concatenate([np.full(s.n_sets, d) for d, s in enumerate(self.inputs)])
        centres = np.concatenate([s.centres_deg for s in self.inputs])
        offsets = np.cumsum([0, *self.shape[:-1]])
        flat_index = self.rule_sets + offsets  # (M, n_inputs)
        return owner, centres, flat_index

    @cached_property
    def _bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lo = np.array([[s.universe_deg[0]] for s in self.inputs])
        hi = np.array([[s.universe_deg[1]] for s in self.inputs])
        return lo, hi

    def log_coefficients(self, sigmas: list[np.ndarray]) -> np.ndarray:
        """(bands * M, S): -1/(2 sigma^2) of each set in each rule, so that the product
        t-norm's log firing is one matrix product with the squared distances."""
        _, _, flat_index = self._flat
        coef = np.zeros((len(sigmas) * self.n_rules, int(sum(self.shape))))
        rules = np.arange(self.n_rules)
        for band, sigma in enumerate(sigmas):
            for d in range(len(self.inputs)):
                sets = flat_index[:, d]
                coef[band * self.n_rules + rules, sets] = -0.5 / sigma[sets] ** 2
        return coef

    def firing(self, theta: np.ndarray, sigmas: list[np.ndarray], coef: np.ndarray) -> np.ndarray:
        """Firing strengths (bands, M, N) of inputs ``theta`` (N, n_inputs), clamped to the
        universe, for set widths ``sigmas`` (and their ``log_coefficients``).

        The coverage check in __post_init__ keeps the largest lower firing of every input
        above 1e-304, so every candidate denominator of the type reduction is positive.
        """
        owner, centres, flat_index = self._flat
        lo, hi = self._bounds
        x = np.minimum(np.maximum(theta.T, lo), hi)  # np.clip costs more on small arrays
        z2 = np.square(x[owner] - centres[:, None])  # (S, N)
        bands = len(sigmas)
        if self.tnorm == "product":  # a sum of log memberships: one matrix product
            log_f = (coef @ z2).reshape(bands, self.n_rules, -1)
        else:
            widths = np.stack(sigmas)[:, :, None]
            log_mu = -0.5 * z2[None] / widths**2  # (bands, S, N)
            log_f = log_mu[:, flat_index.T].min(axis=1)  # (bands, M, N)
        firing: np.ndarray = np.exp(log_f, out=log_f)
        return firing


class _Network:
    """What both networks share: the rule base, shapes, firing over batches, model files.

    Subclasses are frozen dataclasses with ``rules``, ``output_names`` and ``metadata`` fields
    and the set widths ``_sigmas`` their firing uses.
    """

    rules: RuleGrid
    output_names: tuple[str, ...]
    metadata: dict[str, Any]

    @property
    def _sigmas(self) -> list[np.ndarray]:
        raise NotImplementedError  # each network's cached widths

    @property
    def inputs(self) -> tuple[InputSets, ...]:
        return self.rules.inputs

    @property
    def n_rules(self) -> int:
        return self.rules.n_rules

    @property
    def n_outputs(self) -> int:
        return len(self.output_names)

    @cached_property
    def _coef(self) -> np.ndarray:
        return self.rules.log_coefficients(self._sigmas)

    def firing(self, theta: np.ndarray) -> np.ndarray:
        """Firing strengths (bands, M, N) of validated inputs (N, n_inputs)."""
        return self.rules.firing(theta, self._sigmas, self._coef)

    def _per_block(
        self, theta_deg: object, rows: int, layer: Callable[[np.ndarray], np.ndarray]
    ) -> tuple[np.ndarray, bool]:
        """``layer(firing)`` -> (rows, n) over blocks of the inputs; returns (rows, N), single?"""
        theta, single = as_input_batch(theta_deg, len(self.inputs))
        if theta.shape[0] <= _CHUNK:  # the common case, and the latency path
            return layer(self.firing(theta)), single
        out = np.empty((rows, theta.shape[0]))
        for start in range(0, theta.shape[0], _CHUNK):
            block = slice(start, start + _CHUNK)
            out[:, block] = layer(self.firing(theta[block]))
        return out, single

    def save(self, path: str | Path) -> None:
        from .model_file import save_model

        save_model(self, path)

    @classmethod
    def load(cls, path: str | Path) -> Self:
        """Read a model file of this kind (ModelFileError otherwise)."""
        from .model_file import load_model

        return load_model(path, cls)


@dataclass(frozen=True, eq=False)
class IT2FNN(_Network):
    """Interval type-2 fuzzy neural network with interval consequent weights (eq 2), in mm."""

    rules: RuleGrid
    weights_lower: np.ndarray  # (M, n_outputs)
    weights_upper: np.ndarray  # (M, n_outputs)
    output_names: tuple[str, ...] = ("u_x", "u_y")
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        lower, upper = (
            _weights(self.weights_lower, self.rules, self.output_names, "weights_lower"),
            _weights(self.weights_upper, self.rules, self.output_names, "weights_upper"),
        )
        object.__setattr__(self, "weights_lower", lower)
        object.__setattr__(self, "weights_upper", upper)
        object.__setattr__(self, "output_names", tuple(self.output_names))

    @cached_property
    def _sigmas(self) -> list[np.ndarray]:
        return [
            np.concatenate([s.sigma_lower_deg for s in self.inputs]),
            np.concatenate([s.sigma_upper_deg for s in self.inputs]),
        ]

    @cached_property
    def kernel(self) -> SwitchKernel:
        return SwitchKernel.build(self.weights_lower, self.weights_upper)

    def firing_interval(self, theta_deg: object) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper firing strengths (N, M) of the rules (eqs 6-7)."""
        theta, _ = as_input_batch(theta_deg, len(self.inputs))
        f = self.firing(theta)
        return f[0].T, f[1].T

    def predict_interval(self, theta_deg: object) -> tuple[np.ndarray, np.ndarray]:
        """Type-reduced interval ends [u_lower, u_upper] in mm, each shaped like the output."""
        n = self.n_outputs
        best, single = self._per_block(theta_deg, 2 * n, self.kernel.signed_minimum)
        lower, upper = best[:n], -best[n:]
        return (lower[:, 0], upper[:, 0]) if single else (lower.T, upper.T)

    def predict(self, theta_deg: object) -> np.ndarray:
        """Crisp output (eq 11), mm: (n_outputs,) for one input, (N, n_outputs) for a batch."""
        lower, upper = self.predict_interval(theta_deg)
        u: np.ndarray = 0.5 * (lower + upper)
        return u

    def with_weights(
        self, weights_lower: np.ndarray, weights_upper: np.ndarray, **metadata: Any
    ) -> IT2FNN:
        """The same antecedents with other consequents (training produces models this way)."""
        return IT2FNN(
            self.rules,
            weights_lower,
            weights_upper,
            self.output_names,
            {**self.metadata, **metadata},
        )

    def to_t1(self) -> T1FNN:
        """The paper's T1FNN counterpart: widths the mean of each sigma interval, weights the
        midpoints of the interval weights (Section 3)."""
        t1_inputs = tuple(
            InputSets(s.name, s.labels, s.centres_deg, mean, mean, s.universe_deg)
            for s in self.inputs
            for mean in [0.5 * (s.sigma_lower_deg + s.sigma_upper_deg)]
        )
        return T1FNN(
            RuleGrid(t1_inputs, self.rules.tnorm),
            0.5 * (self.weights_lower + self.weights_upper),
            self.output_names,
            dict(self.metadata),
        )


@dataclass(frozen=True, eq=False)
class T1FNN(_Network):
    """Type-1 fuzzy neural network: crisp weights, sets of width ``sigma_upper_deg``."""

    rules: RuleGrid
    weights: np.ndarray  # (M, n_outputs)
    output_names: tuple[str, ...] = ("u_x", "u_y")
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for s in self.rules.inputs:
            if not np.array_equal(s.sigma_lower_deg, s.sigma_upper_deg):
                raise ValueError(f"type-1 input {s.name!r} needs sigma_lower == sigma_upper")
        object.__setattr__(
            self, "weights", _weights(self.weights, self.rules, self.output_names, "weights")
        )
        object.__setattr__(self, "output_names", tuple(self.output_names))

    @cached_property
    def _sigmas(self) -> list[np.ndarray]:
        return [np.concatenate([s.sigma_upper_deg for s in self.inputs])]

    @cached_property
    def _weights_and_ones(self) -> np.ndarray:
        return np.concatenate([self.weights.T, np.ones((1, self.n_rules))])

    def _centroid(self, firing: np.ndarray) -> np.ndarray:
        sums = self._weights_and_ones @ firing[0]  # (n_outputs + 1, N)
        u: np.ndarray = sums[:-1] / sums[-1]
        return u

    def predict(self, theta_deg: object) -> np.ndarray:
        """Crisp output, mm: the firing-weighted average of the rule weights."""
        u, single = self._per_block(theta_deg, self.n_outputs, self._centroid)
        return u[:, 0] if single else u.T

    def predict_interval(self, theta_deg: object) -> tuple[np.ndarray, np.ndarray]:
        """A type-1 network's interval is a point: (u, u), so both networks share one API."""
        u = self.predict(theta_deg)
        return u, u.copy()


def _max_reach(sets: InputSets) -> float:
    """Largest distance, in lower sigmas of the nearest-reaching set, from a universe point."""
    lo, hi = sets.universe_deg
    c, s = sets.centres_deg, sets.sigma_lower_deg

    def reach(x: float) -> float:
        return float(np.min(np.abs(x - c) / s))

    order = np.argsort(c)
    c_sorted, s_sorted = c[order], s[order]
    # between two neighbours the reach peaks where their scaled distances are equal
    meets = (c_sorted[:-1] * s_sorted[1:] + c_sorted[1:] * s_sorted[:-1]) / (
        s_sorted[:-1] + s_sorted[1:]
    )
    points = [lo, hi, *(x for x in meets if lo < x < hi)]
    return max(reach(x) for x in points)


def _weights(value: object, rules: RuleGrid, outputs: tuple[str, ...], name: str) -> np.ndarray:
    array = np.array(value, dtype=float)
    expected = (rules.n_rules, len(outputs))
    if array.shape != expected:
        raise ValueError(f"{name} must have shape {expected} (rules, outputs), got {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"{name} must be finite")
    array.setflags(write=False)
    return array
