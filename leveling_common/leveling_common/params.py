"""ROS parameters declared and read from a node's config dataclass: one way for all nodes.

Each field of a config dataclass becomes one parameter. What ROS needs beyond the default
(description, range, read-only, the type of an empty array) is a ``Param`` spec, given in
the field's metadata (``field(default=..., metadata=param("...", bounds=(lo, hi)))``) or,
for a dataclass of a pure module that knows nothing of ROS, in a table beside the node.

ROS cannot type an empty list: ``[]`` arrives as a byte array. Arrays are therefore
declared with their element type, and an empty list set later is taken as an empty array
of the declared type, so ``ros2 param describe`` shows ``double array``, not ``byte array``.
"""

from __future__ import annotations

import array
import dataclasses
import weakref
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar, Protocol, TypeVar

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.parameter import Parameter

if TYPE_CHECKING:
    from rclpy.node import Node


class _Dataclass(Protocol):
    __dataclass_fields__: ClassVar[dict[str, dataclasses.Field[Any]]]


Config = TypeVar("Config", bound=_Dataclass)

Type = Parameter.Type
_ARRAYS = (Type.DOUBLE_ARRAY, Type.INTEGER_ARRAY, Type.STRING_ARRAY, Type.BOOL_ARRAY)
# Per node: its array parameters and their types (for the empty-list hook).
_ARRAY_TYPES: weakref.WeakKeyDictionary[Node, dict[str, Parameter.Type]] = (
    weakref.WeakKeyDictionary()
)


@dataclass(frozen=True)
class Param:
    """What a parameter declaration needs beyond its name and default.

    Attributes:
        description: for people: meaning and unit.
        bounds: inclusive (low, high) for a number or each element of a number array.
        read_only: fixed at start-up (it cannot change while the node runs).
        type: the ROS type; needed only where the default does not tell (an empty or
            None default).
    """

    description: str
    bounds: tuple[float, float] | None = None
    read_only: bool = False
    type: Parameter.Type | None = None


def param(
    description: str,
    bounds: tuple[float, float] | None = None,
    read_only: bool = False,
    type: Parameter.Type | None = None,
) -> dict[str, Param]:
    """Dataclass field metadata carrying the field's ``Param``."""
    return {"ros": Param(description, bounds, read_only, type)}


def ros_value(value: Any) -> Any:
    """A config value as ROS holds it: tuples flattened into lists, None as ``[]``."""
    if value is None:
        return []
    if isinstance(value, tuple | list):
        return [x for v in value for x in (ros_value(v) if isinstance(v, tuple) else [v])]
    return value


def declare(
    node: Node,
    config: type,
    specs: Mapping[str, Param] | None = None,
    defaults: object | None = None,
) -> None:
    """Declare one parameter per field of the dataclass ``config``.

    Args:
        node: the node to declare on.
        config: the dataclass; each field's ``Param`` is ``specs[name]`` or its metadata.
        specs: specs for dataclasses that cannot carry ROS metadata.
        defaults: an instance whose values are the defaults (else the fields' defaults).

    Raises:
        TypeError: a field without a spec, or an empty default without a declared type.
    """
    for f in dataclasses.fields(config):
        spec = (specs or {}).get(f.name) or f.metadata.get("ros")
        if spec is None:
            raise TypeError(f"{config.__name__}.{f.name}: no ROS parameter spec")
        if defaults is not None:
            value = getattr(defaults, f.name)
        elif f.default_factory is not dataclasses.MISSING:
            value = f.default_factory()
        else:
            value = f.default
        declare_one(node, f.name, ros_value(value), spec)


def declare_one(node: Node, name: str, value: Any, spec: Param) -> None:
    """Declare ``name`` with default ``value`` (a ROS value) and the descriptor of ``spec``."""
    kind = spec.type or _infer(name, value)
    desc = ParameterDescriptor(description=spec.description, read_only=spec.read_only)
    if spec.bounds is not None:
        lo, hi = spec.bounds
        if kind in (Type.INTEGER, Type.INTEGER_ARRAY):
            desc.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
        else:
            desc.floating_point_range = [FloatingPointRange(from_value=lo, to_value=hi)]
    if kind is Type.DOUBLE:
        value = float(value)
    elif kind is Type.DOUBLE_ARRAY:
        value = [float(v) for v in value]
    if kind in _ARRAYS:
        _array_types(node)[name] = kind
    if value == [] and kind in _ARRAYS:
        if spec.read_only:
            raise TypeError(f"parameter {name}: a read-only array needs a non-empty default")
        declared = node.declare_parameter(name, kind, desc)
        if declared.type_ is Type.NOT_SET:  # no override: the empty array of its type
            node.set_parameters([Parameter(name, kind, [])])
    else:
        node.declare_parameter(name, value, desc)


def values(
    node: Node, names: Iterable[str], changes: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """Current values of ``names`` (``changes`` applied) as Python values: arrays as tuples."""
    out = {}
    for name in names:
        value = (changes or {}).get(name, node.get_parameter(name).value)
        out[name] = tuple(value) if isinstance(value, list | tuple | array.array) else value
    return out


def read(node: Node, config: type[Config], changes: Mapping[str, Any] | None = None) -> Config:
    """An instance of the dataclass ``config`` from the node's parameters.

    Arrays become tuples, so the dataclass validates what it would get from Python.
    ``changes`` (name -> ROS value) are the values an on-set callback is asked to accept.

    Raises:
        ValueError, TypeError: what the dataclass refuses (it names the field).
    """
    return config(**values(node, [f.name for f in dataclasses.fields(config)], changes))


def _infer(name: str, value: Any) -> Parameter.Type:
    numbers = isinstance(value, list) and all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in value
    )
    if value and numbers and any(isinstance(v, float) for v in value):
        return Type.DOUBLE_ARRAY
    try:
        kind: Parameter.Type = Type.from_parameter_value(value)
    except TypeError:
        kind = Type.NOT_SET
    if kind in (Type.BYTE_ARRAY, Type.NOT_SET):
        raise TypeError(f"parameter {name}: default {value!r} needs a declared type")
    return kind


def _array_types(node: Node) -> dict[str, Parameter.Type]:
    """The node's array parameters and their types; registers the empty-list hook once."""
    kinds = _ARRAY_TYPES.get(node)
    if kinds is None:
        kinds = _ARRAY_TYPES[node] = {}
        node.add_pre_set_parameters_callback(lambda params: _typed_empty_lists(kinds, params))
    return kinds


def _typed_empty_lists(
    kinds: Mapping[str, Parameter.Type], params: list[Parameter]
) -> list[Parameter]:
    """An empty list (a byte array to ROS) set on an array parameter: that array, empty."""
    return [
        Parameter(p.name, kinds[p.name], [])
        if p.name in kinds and p.type_ is Type.BYTE_ARRAY and not p.value
        else p
        for p in params
    ]
