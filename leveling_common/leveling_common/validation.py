"""Checks of config dataclass fields, with messages that name the field (pure).

Every config in the project (policy tuning, episode and replay options) rejects a field that
is not a real number of the expected sign in ``__post_init__``; these are the one way to
say so, so the same mistake reads the same everywhere.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any


def number(name: str, value: Any) -> float:
    """``value`` as a float; bools and non-numbers are refused.

    Raises:
        ValueError: ``{name} must be a number, got ...``.
    """
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{name} must be a number, got {value!r}")
    return float(value)


def finite(config: object, *names: str) -> None:
    """Each field ``names`` of ``config`` is a finite number."""
    for name in names:
        value = number(name, getattr(config, name))
        if not math.isfinite(value):
            raise ValueError(f"{name} must be a finite number, got {value}")


def positive_finite(config: object, *names: str) -> None:
    """Each field ``names`` of ``config`` is a finite number > 0."""
    for name in names:
        value = number(name, getattr(config, name))
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} must be a positive finite number, got {value}")


def distinct_names(config: object, name: str, count: int) -> None:
    """Field ``name`` of ``config`` holds ``count`` different, non-empty names."""
    names = tuple(getattr(config, name))
    if len(names) != count or len(set(names)) != count or "" in names:
        raise ValueError(f"{name} must be {count} different names, got {list(names)}")


def non_negative_finite(config: object, *names: str) -> None:
    """Each field ``names`` of ``config`` is a finite number >= 0."""
    for name in names:
        value = number(name, getattr(config, name))
        if not (math.isfinite(value) and value >= 0.0):
            raise ValueError(f"{name} must be a non-negative finite number, got {value}")


def all_finite(config: object) -> None:
    """Every field of the dataclass ``config`` holds finite numbers only (in nested tuples
    and lists too; a None field is unset and passes)."""
    for f in dataclasses.fields(config):  # type: ignore[arg-type]  # any dataclass instance
        value = getattr(config, f.name)
        stack = [value]
        while stack:
            v = stack.pop()
            if isinstance(v, tuple | list):
                stack.extend(v)
            elif v is not None and (
                isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v)
            ):
                raise ValueError(f"{f.name} must hold finite numbers, got {value!r}")
