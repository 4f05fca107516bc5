"""What a study runs: its factors and levels, its conditions, and the episodes of each pair.

A study spec (the default is study_default.yaml beside this module; `--spec FILE` replaces
any of its keys) lists factors, each an EpisodeSpec field, a `rig:`/`sensor:` field of
RigParams/InclinometerParams, or the training-data tolerance, with its levels. A field the
simulator does not have is refused with an error naming it, so a level can never silently
do nothing. Every random choice of pair i of a condition (its episode seed, its payload
draw) comes from a SeedSequence keyed by (study seed, field, level, i) alone, so the numbers
do not depend on how the pairs are split into batches, processes or cluster workers.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from angle_sensor_sim.model import InclinometerParams
from cable_rig_sim.engines import ENGINES, unknown_engine
from cable_rig_sim.params import RigParams
from leveling_controller.policy import DEFAULT_MODEL_PATH
from leveling_evaluation.episodes import EpisodeSpec

DEFAULT_SPEC_PATH = Path(__file__).with_name("study_default.yaml")
TRAINING_FIELD = "operator_tolerance_deg"
# EpisodeSpec fields a study may set; the others are the study's own (controller, start, seed...).
EPISODE_FIELDS = (
    "payload_mass_kg",
    "cog_depth_m",
    "noise_std_deg",
    "bias_deg",
    "wind_force_std_n",
    "unit_backlash_mm",
    "drift_deg_per_sqrt_s",
    "misalignment_deg",
)
SPEC_KEYS = (
    "episodes",
    "duration_s",
    "bootstrap",
    "batch_pairs",
    "protocol_repeats",
    "starts_deg",
    "defaults",
    "training_adjustments",
    "training_stretch_adjustments",
    "factors",
    "engine",
)
NOMINAL = "nominal"


class StudySpecError(ValueError):
    """A study spec that cannot be run; the message says which key and why."""


@dataclass(frozen=True)
class Factor:
    name: str
    field: str
    unit: str
    levels: tuple[object, ...]  # numbers, or (lo, hi) ranges


@dataclass(frozen=True)
class Condition:
    """One level of one factor (or the nominal condition: factor "nominal", no field)."""

    factor: str
    field: str
    level: object  # number, (lo, hi), or None for nominal

    @property
    def label(self) -> str:
        return level_label(self.level)

    @property
    def slug(self) -> str:
        safe = "".join(c if c.isalnum() or c in ".-" else "_" for c in f"{self.field}_{self.label}")
        return NOMINAL if self.field == "" else safe


@dataclass(frozen=True)
class StudySpec:
    episodes: int
    duration_s: float
    bootstrap: int
    batch_pairs: int
    protocol_repeats: int
    starts_deg: tuple[tuple[float, float], ...]
    defaults: tuple[tuple[str, object], ...]
    training_adjustments: int
    factors: tuple[Factor, ...]
    engine: str = "native"  # the rig's engine of every episode (cable_rig_sim.engines)
    # A training session runs as stretches of this many adjustments side by side
    # (manual_session.simulate_session); 0: one stretch, as the shipped session.
    training_stretch_adjustments: int = 10

    def conditions(self) -> list[Condition]:
        """The nominal condition, then each level of each factor with levels, in spec order."""
        out = [Condition(NOMINAL, "", None)]
        for f in self.factors:
            out += [Condition(f.name, f.field, level) for level in f.levels]
        return out

    @property
    def pending(self) -> list[Factor]:
        """Factors declared without levels yet (not run, listed in the results)."""
        return [f for f in self.factors if not f.levels]

    def condition_key(self, condition: Condition, seed: int) -> str:
        """A hash of everything that decides a condition's numbers (not the batching): the
        spec, the seed, and the code and shipped model that simulate it (`code_fingerprint`),
        so that a resumed study never mixes in records of an older simulator."""
        doc = {
            "seed": seed,
            "code": code_fingerprint(),
            "condition": [condition.field, condition.label],
            **{k: v for k, v in self.to_json().items() if k not in ("factors", "batch_pairs")},
        }
        return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:12]

    def to_json(self) -> dict[str, object]:
        doc = dataclasses.asdict(self)
        doc["defaults"] = dict(self.defaults)
        return json.loads(json.dumps(doc))


@functools.cache
def code_fingerprint() -> str:
    """A hash of what decides an episode's numbers: the sources of the rig, the sensor
    model, the networks and their training, the policy, the episode runner and the
    manual-session simulator, and the shipped model's file."""
    import angle_sensor_sim
    import cable_rig_sim
    import leveling_controller
    import leveling_evaluation
    import leveling_training
    import t2fnn_core

    def sources(package: object) -> list[Path]:
        return sorted(Path(str(getattr(package, "__file__", ""))).parent.glob("*.py"))

    files = [
        *sources(cable_rig_sim),
        *sources(angle_sensor_sim),
        *sources(t2fnn_core),
        Path(str(leveling_controller.__file__)).with_name("policy.py"),
        *sources(leveling_evaluation),
        *sources(leveling_training),
        DEFAULT_MODEL_PATH,
    ]
    digest = hashlib.sha256()
    for path in files:
        digest.update(path.name.encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()[:16]


def level_label(level: object) -> str:
    if level is None:
        return "default"
    if isinstance(level, tuple):
        return "-".join(f"{v:g}" for v in level)
    return f"{level:g}"


def _field_default(field: str) -> object:
    """The default value of a factor's field; StudySpecError if the field does not exist."""
    if field == TRAINING_FIELD:
        return None
    kind, _, name = field.partition(":")
    if name:
        cls = {"rig": RigParams, "sensor": InclinometerParams}.get(kind)
        if cls is None:
            raise StudySpecError(f"field {field!r}: the prefix must be rig: or sensor:")
        known = {f.name: f for f in dataclasses.fields(cls)}
        if name not in known:
            raise StudySpecError(
                f"field {field!r}: {cls.__name__} has no field {name!r} "
                "(is the simulator that adds it merged?)"
            )
        f = known[name]
        if f.default is not dataclasses.MISSING:
            return f.default
        if f.default_factory is not dataclasses.MISSING:
            return f.default_factory()
        raise StudySpecError(f"field {field!r}: {cls.__name__}.{name} has no default")
    if field not in EPISODE_FIELDS:
        raise StudySpecError(
            f"field {field!r} is not one of {', '.join(EPISODE_FIELDS)}, "
            f"rig:NAME, sensor:NAME or {TRAINING_FIELD}"
        )
    return next(f.default for f in dataclasses.fields(EpisodeSpec) if f.name == field)


def _level(field: str, value: object) -> object:
    """A level as a float or a (lo, hi) range of floats, checked."""
    if isinstance(value, list | tuple):
        if len(value) != 2 or not all(isinstance(v, int | float) for v in value):
            raise StudySpecError(f"{field}: a range level is [lo, hi], got {value!r}")
        lo, hi = float(value[0]), float(value[1])
        if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
            raise StudySpecError(f"{field}: a range level needs finite lo <= hi, got {value!r}")
        return (lo, hi)
    if field == TRAINING_FIELD:
        raise StudySpecError(f"{field}: a level is a tolerance range [lo, hi], got {value!r}")
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise StudySpecError(f"{field}: a level is a finite number or [lo, hi], got {value!r}")
    return float(value)


def _positive_int(doc: dict, key: str, minimum: int = 1) -> int:
    value = doc[key]
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise StudySpecError(f"{key} must be an integer >= {minimum}, got {value!r}")
    return value


def load_spec(
    path: Path | None = None, episodes: int | None = None, engine: str | None = None
) -> StudySpec:
    """The default spec, with the keys of a YAML/JSON file, --episodes and --engine over it."""
    doc = yaml.safe_load(DEFAULT_SPEC_PATH.read_text())
    if path is not None:
        try:
            override = yaml.safe_load(Path(path).read_text())  # JSON is YAML
        except yaml.YAMLError as error:
            raise StudySpecError(f"{path}: not YAML or JSON ({error})") from None
        if not isinstance(override, dict):
            raise StudySpecError(f"{path}: a study spec is a mapping of {', '.join(SPEC_KEYS)}")
        unknown = sorted(set(override) - set(SPEC_KEYS))
        if unknown:
            raise StudySpecError(f"{path}: unknown key(s) {', '.join(unknown)}")
        doc.update(override)
    if episodes is not None:
        doc["episodes"] = episodes
    if engine is not None:
        doc["engine"] = engine
    return parse_spec(doc)


def parse_spec(doc: dict) -> StudySpec:
    """A checked StudySpec from a complete spec mapping."""
    starts = tuple((float(a), float(b)) for a, b in doc["starts_deg"])
    if not starts:
        raise StudySpecError("starts_deg needs at least one start")
    episodes = _positive_int(doc, "episodes", 2 * len(starts))  # two pairs per start for a STD
    duration_s = float(doc["duration_s"])
    if not duration_s > 0:
        raise StudySpecError(f"duration_s must be > 0, got {duration_s}")
    defaults = doc.get("defaults") or {}
    for field in defaults:
        if field == TRAINING_FIELD:
            raise StudySpecError(
                f"defaults: {field} is a factor only (the default is the shipped model)"
            )
        _field_default(field)
    factors = []
    names = set()
    for i, f in enumerate(doc["factors"]):
        if not isinstance(f, dict) or not {"name", "field", "levels"} <= set(f):
            raise StudySpecError(f"factors[{i}] needs name, field and levels")
        if f["name"] in names or f["name"] == NOMINAL:
            raise StudySpecError(f"factors[{i}]: name {f['name']!r} is used twice or reserved")
        names.add(f["name"])
        levels = tuple(_level(f["field"], v) for v in f["levels"] or ())
        if levels:
            _field_default(f["field"])  # declared without levels: checked once it has some
        if len({level_label(v) for v in levels}) != len(levels):
            raise StudySpecError(f"factors[{i}] ({f['name']}): a level is listed twice")
        factors.append(Factor(str(f["name"]), str(f["field"]), str(f.get("unit", "")), levels))
    return StudySpec(
        episodes=episodes,
        duration_s=duration_s,
        bootstrap=_positive_int(doc, "bootstrap", 100),
        batch_pairs=_positive_int(doc, "batch_pairs"),
        protocol_repeats=_positive_int(doc, "protocol_repeats"),
        starts_deg=starts,
        defaults=tuple(sorted((str(k), _level(str(k), v)) for k, v in defaults.items())),
        training_adjustments=_positive_int(doc, "training_adjustments"),
        factors=tuple(factors),
        engine=_engine(doc.get("engine", "native")),
        training_stretch_adjustments=_positive_int(
            {"training_stretch_adjustments": StudySpec.training_stretch_adjustments, **doc},
            "training_stretch_adjustments",
            0,
        ),
    )


def _engine(value: object) -> str:
    if value not in ENGINES:
        raise StudySpecError(str(unknown_engine(value)))
    return str(value)


def default_value(field: str, spec: StudySpec) -> object:
    """The nominal value of a field: the spec's default, else the simulator's."""
    return dict(spec.defaults).get(field, _field_default(field))


def _crc(text: str) -> int:
    return zlib.crc32(text.encode())


# Streams of one condition: the pairs' draws, the bootstrap, training sessions, 5-run protocols.
PAIR_STREAM, BOOTSTRAP_STREAM, TRAINING_STREAM, PROTOCOL_STREAM = range(4)


def seed_sequence(
    seed: int, condition: Condition, stream: int, *index: int
) -> np.random.SeedSequence:
    """The random stream keyed by (study seed, field, level, stream, index) only."""
    key = (_crc(condition.field), _crc(condition.label), stream, *index)
    return np.random.SeedSequence(seed, spawn_key=key)


def training_seed(seed: int, condition: Condition, session: int = 0) -> int:
    """The seed of a training level's simulated session: session 0 is the study's model,
    further ones (`leveling-experiment sessions`) draw from the same stream, indexed."""
    index = (session,) if session else ()
    return int(seed_sequence(seed, condition, TRAINING_STREAM, *index).generate_state(1)[0])


def _draw(value: object, default: object, rng: np.random.Generator) -> object:
    """A value for one pair: a (lo, hi) range is drawn uniformly (per axis for a field of
    several axes), a number is used as is (on every axis)."""
    axes = len(default) if isinstance(default, tuple) else 0
    if isinstance(value, tuple):
        draws = tuple(float(rng.uniform(*value)) for _ in range(max(axes, 1)))
        return draws if axes else draws[0]
    return (value,) * axes if axes else value


def pair_specs(
    spec: StudySpec, condition: Condition, seed: int, index: int, model_path: str = ""
) -> tuple[EpisodeSpec, EpisodeSpec]:
    """The T2FNN and T1FNN episodes of pair `index`: equal but for the network."""
    rng = np.random.default_rng(seed_sequence(seed, condition, PAIR_STREAM, index))
    episode_seed = int(rng.integers(0, 2**31 - 1))
    values = dict(spec.defaults)
    if condition.field and condition.field != TRAINING_FIELD:
        values[condition.field] = condition.level
    # EpisodeSpec fields named by the study file at run time (checked by _field_default).
    kwargs: dict[str, Any] = {}
    extra: dict[str, list[tuple[str, object]]] = {"rig": [], "sensor": []}
    for field in sorted(values):  # a fixed order of draws
        value = _draw(values[field], _field_default(field), rng)
        kind, _, name = field.partition(":")
        if name:
            extra[kind].append((name, value))
        else:
            kwargs[field] = value
    start = spec.starts_deg[index % len(spec.starts_deg)]
    common: dict[str, Any] = dict(
        initial_deg=start,
        seed=episode_seed,
        model_path=model_path,
        duration_s=spec.duration_s,
        engine=spec.engine,
        rig=tuple(extra["rig"]),
        sensor=tuple(extra["sensor"]),
        **kwargs,
    )
    return EpisodeSpec("t2fnn", **common), EpisodeSpec("t1fnn", **common)
