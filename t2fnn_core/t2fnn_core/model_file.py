"""Model files: versioned JSON, validated on load with errors that name the field.

Layout (format "t2fnn-model", version 1)::

    {"format": "t2fnn-model", "version": 1, "kind": "it2fnn" | "t1fnn",
     "tnorm": "product" | "minimum",
     "inputs": [{"name", "labels", "centres_deg", "sigma_lower_deg", "sigma_upper_deg",
                 "universe_deg": [lo, hi]}, ...],
     "outputs": ["u_x", "u_y"],
     "weights_lower_mm": [[...per output] per rule], "weights_upper_mm": ...   (it2fnn)
     "weights_mm": ...                                                         (t1fnn)
     "metadata": {...}}

Rules are the grid of the input sets in RuleGrid order (rule k = i * n_y + j).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, NoReturn, TypeVar, overload

import numpy as np

from .fuzzy_sets import InputSets
from .network import IT2FNN, T1FNN, RuleGrid, _Network

FORMAT = "t2fnn-model"
VERSION = 1
Model = TypeVar("Model", bound=_Network)


class ModelFileError(ValueError):
    """A model file that cannot be used; the message names the file and the field."""


def save_model(model: _Network, path: str | Path) -> None:
    """Write ``model`` as JSON (atomically: a crash never leaves half a file)."""
    if isinstance(model, IT2FNN):
        kind = "it2fnn"
        weights = {
            "weights_lower_mm": model.weights_lower.tolist(),
            "weights_upper_mm": model.weights_upper.tolist(),
        }
    elif isinstance(model, T1FNN):
        kind, weights = "t1fnn", {"weights_mm": model.weights.tolist()}
    else:
        raise TypeError(f"not a model: {type(model).__name__}")
    doc: dict[str, Any] = {
        "format": FORMAT,
        "version": VERSION,
        "kind": kind,
        "tnorm": model.rules.tnorm,
        "inputs": [
            {
                "name": s.name,
                "labels": list(s.labels),
                "centres_deg": s.centres_deg.tolist(),
                "sigma_lower_deg": s.sigma_lower_deg.tolist(),
                "sigma_upper_deg": s.sigma_upper_deg.tolist(),
                "universe_deg": list(s.universe_deg),
            }
            for s in model.inputs
        ],
        "outputs": list(model.output_names),
        **weights,
        "metadata": model.metadata,
    }
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(doc, indent=1) + "\n")
    tmp.replace(path)


@overload
def load_model(path: str | Path, expected: None = None) -> IT2FNN | T1FNN: ...
@overload
def load_model(path: str | Path, expected: type[Model]) -> Model: ...
def load_model(path: str | Path, expected: type[_Network] | None = None) -> _Network:
    """Read and validate a model file; ``expected`` restricts the kind."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise ModelFileError(f"{path}: no such model file") from None
    except (OSError, UnicodeDecodeError) as error:
        raise ModelFileError(f"{path}: cannot read model file: {error}") from None
    except json.JSONDecodeError as error:
        raise ModelFileError(f"{path}: not JSON ({error.msg} at line {error.lineno})") from None
    check = _Checker(path)
    check.that(isinstance(doc, dict), "", "a JSON object")
    check.that(doc.get("format") == FORMAT, "format", f"{FORMAT!r}")
    check.that(doc.get("version") == VERSION, "version", f"{VERSION} (this reader's version)")
    kind = doc.get("kind")
    check.that(kind in ("it2fnn", "t1fnn"), "kind", "'it2fnn' or 't1fnn'")
    cls = IT2FNN if kind == "it2fnn" else T1FNN
    if expected is not None:
        check.that(cls is expected, "kind", f"{'it2fnn' if expected is IT2FNN else 't1fnn'}")
    tnorm = doc.get("tnorm")
    check.that(tnorm in ("product", "minimum"), "tnorm", "'product' or 'minimum'")
    raw_inputs = doc.get("inputs")
    if not (isinstance(raw_inputs, list) and raw_inputs):
        check.fail("inputs", "a non-empty list")
    inputs = tuple(check.input_sets(raw, f"inputs[{d}]") for d, raw in enumerate(raw_inputs))
    outputs = doc.get("outputs")
    if not (isinstance(outputs, list) and outputs and all(isinstance(o, str) for o in outputs)):
        check.fail("outputs", "a non-empty list of names")
    try:
        rules = RuleGrid(inputs, tnorm)
    except ValueError as error:
        raise ModelFileError(f"{path}: {error}") from None
    shape = (rules.n_rules, len(outputs))
    metadata = doc.get("metadata", {})
    check.that(isinstance(metadata, dict), "metadata", "an object")
    if cls is IT2FNN:
        lower = check.matrix(doc.get("weights_lower_mm"), "weights_lower_mm", shape)
        upper = check.matrix(doc.get("weights_upper_mm"), "weights_upper_mm", shape)
        bad = np.argwhere(lower > upper)
        check.that(
            bad.size == 0,
            "weights_lower_mm",
            "lower <= upper for every rule and output"
            + (f" (rule {bad[0][0]}, output {bad[0][1]} is not)" if bad.size else ""),
        )
        return IT2FNN(rules, lower, upper, tuple(outputs), metadata)
    weights = check.matrix(doc.get("weights_mm"), "weights_mm", shape)
    try:
        return T1FNN(rules, weights, tuple(outputs), metadata)
    except ValueError as error:
        raise ModelFileError(f"{path}: {error}") from None


class _Checker:
    def __init__(self, path: Path) -> None:
        self.path = path

    def that(self, ok: bool, field: str, expected: str) -> None:
        if not ok:
            self.fail(field, expected)

    def fail(self, field: str, expected: str) -> NoReturn:
        where = f"field {field!r}" if field else "top level"
        raise ModelFileError(f"{self.path}: {where}: expected {expected}")

    def numbers(self, value: object, field: str, length: int | None = None) -> np.ndarray:
        ok = (
            isinstance(value, list)
            and all(
                isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
                for v in value
            )
            and (length is None or len(value) == length)
        )
        count = f"{length} " if length is not None else ""
        self.that(ok, field, f"a list of {count}finite numbers")
        return np.array(value, dtype=float)

    def matrix(self, value: object, field: str, shape: tuple[int, int]) -> np.ndarray:
        if not (isinstance(value, list) and len(value) == shape[0]):
            self.fail(field, f"{shape[0]} rows (one per rule) of {shape[1]} numbers")
        return np.stack(
            [self.numbers(row, f"{field}[{k}]", shape[1]) for k, row in enumerate(value)]
        )

    def input_sets(self, raw: object, field: str) -> InputSets:
        if not isinstance(raw, dict):
            self.fail(field, "an object")
        name = raw.get("name")
        if not (isinstance(name, str) and name):
            self.fail(f"{field}.name", "a name")
        centres = self.numbers(raw.get("centres_deg"), f"{field}.centres_deg")
        n = len(centres)
        self.that(n > 0, f"{field}.centres_deg", "at least one set")
        lower = self.numbers(raw.get("sigma_lower_deg"), f"{field}.sigma_lower_deg", n)
        upper = self.numbers(raw.get("sigma_upper_deg"), f"{field}.sigma_upper_deg", n)
        self.that(bool(np.all(lower > 0)), f"{field}.sigma_lower_deg", "positive widths")
        self.that(
            bool(np.all(upper >= lower)), f"{field}.sigma_upper_deg", "widths >= sigma_lower_deg"
        )
        labels = raw.get("labels")
        if not (
            isinstance(labels, list)
            and len(labels) == n
            and all(isinstance(x, str) for x in labels)
        ):
            self.fail(f"{field}.labels", f"{n} strings")
        universe = self.numbers(raw.get("universe_deg"), f"{field}.universe_deg", 2)
        self.that(bool(universe[0] < universe[1]), f"{field}.universe_deg", "[lo, hi] with lo < hi")
        return InputSets(name, tuple(labels), centres, lower, upper, (universe[0], universe[1]))
