"""Read a ROS 2 XML launch file into the processes it starts, without the launch package.

``ros2 launch`` (launch, launch_ros) is not on PyPI, but the demo supervisor must start the
stack from the same ``leveling.launch.xml`` that ``ros2 launch`` reads, so the file is
exercised wherever the project runs. This module interprets exactly the subset of the
launch_xml frontend that the project's files use, with the meaning launch_ros gives it:

- ``<launch>`` root; ``<arg name default description>`` (a command-line value wins over
  the default; no default and no value is an error); ``<let name value>``;
- ``<group>`` (scoped: its ``let`` and namespace end with it) and
  ``<push_ros_namespace namespace>`` (relative names join the enclosing namespace);
- ``<node pkg exec name namespace output args>`` with ``<param from>`` (a parameter file),
  ``<param name value type>`` (type str, float, int or bool; untyped values are YAML, as
  rcl reads ``-p``) and ``<remap from to>``;
- ``if`` / ``unless`` on ``group``, ``let``, ``push_ros_namespace`` and ``node``
  (true/false/1/0);
- substitutions ``$(var name)`` and ``$(find-pkg-share pkg)``.

Anything else is refused with one line naming the file and line: the file may only use
what both interpreters understand. A node becomes a `Process`: the executable
``lib/<pkg>/<exec>`` and its arguments with ``--ros-args -r __node:= -r __ns:=
--params-file / -p ... -r from:=to``, in the file's order.
"""

from __future__ import annotations

import os
import re
import shlex
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from xml.parsers import expat

MARKERS = Path("share/ament_index/resource_index/packages")
_ACTIONS = {
    "arg": {"name", "default", "description"},
    "let": {"name", "value", "if", "unless"},
    "group": {"if", "unless"},
    "push_ros_namespace": {"namespace", "if", "unless"},
    "node": {"pkg", "exec", "name", "namespace", "output", "args", "if", "unless"},
}
_NODE_CHILDREN = {"param": {"name", "value", "type", "from"}, "remap": {"from", "to"}}
_OUTPUTS = {"screen", "log", "both"}
_SUBSTITUTION = re.compile(r"\$\(([^()]*)\)")
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


class LaunchFileError(ValueError):
    """A launch file this interpreter cannot run; the message is one line naming file:line."""


@dataclass(frozen=True)
class Process:
    """One node to start: ``<prefix>/lib/<package>/<executable> *arguments``."""

    package: str
    executable: str
    name: str
    namespace: str  # absolute; "" for the root namespace
    arguments: tuple[str, ...]
    output: str = "log"

    @property
    def fqn(self) -> str:
        """The node's fully qualified name, e.g. ``/cellA/leveling_controller``."""
        return f"{self.namespace}/{self.name}"


@dataclass(frozen=True)
class LaunchPlan:
    """What a launch file starts, and the launch configuration at its top level."""

    processes: tuple[Process, ...]
    variables: dict[str, str]


@dataclass
class _Element:
    tag: str
    attrs: dict[str, str]
    line: int
    children: list[_Element] = field(default_factory=list)


def ament_prefixes() -> list[Path]:
    """AMENT_PREFIX_PATH, then this interpreter's prefix (where `make venv` installs)."""
    found = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    return [*found, Path(sys.prefix)] if Path(sys.prefix) not in found else found


def find_package_share(package: str) -> Path:
    """``<prefix>/share/<package>`` of the first prefix whose ament index lists the package.

    Raises:
        LookupError: no prefix lists it.
    """
    for prefix in ament_prefixes():
        if (prefix / MARKERS / package).is_file():
            return prefix / "share" / package
    raise LookupError(f"package '{package}' not found in the ament index (AMENT_PREFIX_PATH)")


def find_executable(package: str, executable: str) -> Path:
    """``<prefix>/lib/<package>/<executable>``, as ``ros2 run`` finds it.

    Raises:
        LookupError: no prefix has it.
    """
    for prefix in ament_prefixes():
        path = prefix / "lib" / package / executable
        if (prefix / MARKERS / package).is_file() and os.access(path, os.X_OK):
            return path
    raise LookupError(f"no executable '{executable}' in package '{package}' (run `make venv`)")


def load(
    path: Path,
    arguments: Mapping[str, str] | None = None,
    share: Callable[[str], Path] = find_package_share,
) -> LaunchPlan:
    """The processes the launch file at path starts with these ``name:=value`` arguments.

    Raises:
        LaunchFileError: unreadable or malformed file, a tag, attribute or substitution
            outside the subset, a missing or undeclared argument, a bad value.
    """
    return _Interpreter(Path(path), dict(arguments or {}), share).run()


def _parse(path: Path) -> _Element:
    """The XML tree with line numbers (expat, the parser under xml.etree)."""
    root = _Element("", {}, 0)
    stack = [root]
    parser = expat.ParserCreate()

    def start(tag: str, attrs: dict[str, str]) -> None:
        element = _Element(tag, attrs, parser.CurrentLineNumber)
        stack[-1].children.append(element)
        stack.append(element)

    parser.StartElementHandler = start
    parser.EndElementHandler = lambda _tag: stack.pop()
    try:
        parser.Parse(path.read_bytes(), True)
    except OSError as error:
        raise LaunchFileError(f"{path}: cannot read: {error.strerror}") from None
    except expat.ExpatError as error:
        raise LaunchFileError(f"{path}:{error.lineno}: not well-formed XML ({error})") from None
    return root.children[0]


def _namespace(base: str | None, ns: str | None) -> str | None:
    """launch_ros's rule: a relative ns joins base, an absolute one replaces it."""
    if ns is None:
        joined = base
    elif not base or ns.startswith("/"):
        joined = ns
    else:
        joined = ("" if base == "/" else base) + "/" + ns
    if joined is None:
        return None
    joined = "/" + joined.lstrip("/") if not joined.startswith("/") else joined
    return joined if joined == "/" else joined.rstrip("/")


class _Interpreter:
    def __init__(self, path: Path, overrides: dict[str, str], share: Callable[[str], Path]):
        self.path = path
        self.overrides = overrides
        self.share = share
        self.processes: list[Process] = []
        self.declared: set[str] = set()

    def fail(self, element: _Element, message: str) -> LaunchFileError:
        return LaunchFileError(f"{self.path}:{element.line}: {message}")

    def run(self) -> LaunchPlan:
        root = _parse(self.path)
        if root.tag != "launch":
            raise self.fail(root, f"root element must be <launch>, not <{root.tag}>")
        self.check_attributes(root, set())
        scope: dict[str, str] = {}
        self.actions(root.children, scope, None)
        unknown = sorted(set(self.overrides) - self.declared)
        if unknown:
            raise LaunchFileError(
                f"{self.path}: no such argument {', '.join(unknown)} "
                f"(declared: {', '.join(sorted(self.declared))})"
            )
        return LaunchPlan(tuple(self.processes), scope)

    def check_attributes(self, element: _Element, allowed: set[str]) -> None:
        extra = sorted(set(element.attrs) - allowed)
        if extra:
            raise self.fail(element, f"<{element.tag}> does not take attribute {extra[0]!r}")

    def required(self, element: _Element, name: str, scope: dict[str, str]) -> str:
        if name not in element.attrs:
            raise self.fail(element, f"<{element.tag}> needs attribute {name!r}")
        return self.substitute(element, element.attrs[name], scope)

    def substitute(self, element: _Element, text: str, scope: dict[str, str]) -> str:
        return "".join(self.parts(element, text, scope))

    def parts(self, element: _Element, text: str, scope: dict[str, str]) -> list[str]:
        """text split into literal text (even indices) and substituted values (odd)."""
        out: list[str] = []
        pos = 0
        for match in _SUBSTITUTION.finditer(text):
            out.append(text[pos : match.start()])
            kind, *args = match.group(1).split()
            if kind == "var" and len(args) == 1:
                if args[0] not in scope:
                    raise self.fail(element, f"$(var {args[0]}): no such argument or let")
                out.append(scope[args[0]])
            elif kind == "find-pkg-share" and len(args) == 1:
                try:
                    out.append(str(self.share(args[0])))
                except LookupError as error:
                    raise self.fail(element, str(error)) from None
            else:
                raise self.fail(element, f"unsupported substitution {match.group(0)!r}")
            pos = match.end()
        rest = text[pos:]
        if "$(" in rest:
            raise self.fail(element, f"unsupported or unclosed substitution in {text!r}")
        out.append(rest)
        return out

    def condition(self, element: _Element, scope: dict[str, str]) -> bool:
        """False when ``if`` is false or ``unless`` is true."""
        for attr, wanted in (("if", True), ("unless", False)):
            if attr in element.attrs:
                value = self.substitute(element, element.attrs[attr], scope).strip().lower()
                if value not in ("true", "false", "1", "0"):
                    raise self.fail(element, f"{attr}={value!r}: expected true/false/1/0")
                if (value in ("true", "1")) != wanted:
                    return False
        return True

    def actions(self, elements: list[_Element], scope: dict[str, str], ns: str | None) -> None:
        for element in elements:
            if element.tag not in _ACTIONS:
                raise self.fail(element, f"unsupported tag <{element.tag}>")
            self.check_attributes(element, _ACTIONS[element.tag])
            if element.tag != "node" and element.children and element.tag != "group":
                raise self.fail(element, f"<{element.tag}> takes no child elements")
            if not self.condition(element, scope):
                continue
            if element.tag == "arg":
                self.arg(element, scope)
            elif element.tag == "let":
                scope[self.name(element)] = self.required(element, "value", scope)
            elif element.tag == "push_ros_namespace":
                ns = _namespace(ns, self.required(element, "namespace", scope))
                self.validate_namespace(element, ns or "")
            elif element.tag == "group":
                self.actions(element.children, dict(scope), ns)
            else:
                self.processes.append(self.node(element, scope, ns))

    def name(self, element: _Element) -> str:
        name = element.attrs.get("name", "")
        if not _NAME.fullmatch(name):
            raise self.fail(element, f"<{element.tag}> needs a name (letters, digits, _)")
        return name

    def arg(self, element: _Element, scope: dict[str, str]) -> None:
        name = self.name(element)
        self.declared.add(name)
        if name in self.overrides:
            scope[name] = self.overrides[name]
        elif "default" in element.attrs:
            scope[name] = self.substitute(element, element.attrs["default"], scope)
        else:
            raise self.fail(element, f"argument {name!r} has no default: pass {name}:=<value>")

    def validate_namespace(self, element: _Element, ns: str) -> None:
        tokens = ns.strip("/").split("/") if ns.strip("/") else []
        if any(not _NAME.fullmatch(t) for t in tokens) or "//" in ns:
            raise self.fail(element, f"invalid ROS namespace {ns!r}")

    def node(self, element: _Element, scope: dict[str, str], base_ns: str | None) -> Process:
        package = self.required(element, "pkg", scope)
        executable = self.required(element, "exec", scope)
        name = self.substitute(element, element.attrs.get("name", executable), scope)
        if not _NAME.fullmatch(name):
            raise self.fail(element, f"invalid node name {name!r}")
        own = element.attrs.get("namespace")
        ns = _namespace(base_ns, None if own is None else self.substitute(element, own, scope))
        self.validate_namespace(element, ns or "")
        output = element.attrs.get("output", "log")
        if output not in _OUTPUTS:
            raise self.fail(element, f"output={output!r}: expected {', '.join(sorted(_OUTPUTS))}")
        args = self.command_line(element, element.attrs.get("args", ""), scope)
        ros = ["--ros-args", "-r", f"__node:={name}"]
        if ns not in (None, "/"):
            ros += ["-r", f"__ns:={ns}"]
        for child in element.children:
            if child.tag not in _NODE_CHILDREN:
                raise self.fail(child, f"unsupported tag <{child.tag}> in <node>")
            self.check_attributes(child, _NODE_CHILDREN[child.tag])
            ros += self.param(child, scope) if child.tag == "param" else self.remap(child, scope)
        namespace = "" if ns in (None, "/") else ns
        return Process(package, executable, name, namespace, (*args, *ros), output)

    def command_line(self, element: _Element, text: str, scope: dict[str, str]) -> list[str]:
        """launch's rule: literal text splits at spaces, a substituted value never does."""
        words: list[str] = []
        open_word = False  # no space since the last word: the next part continues it
        for i, part in enumerate(self.parts(element, text, scope)):
            if i % 2:  # a substituted value
                if open_word:
                    words[-1] += part
                else:
                    words.append(part)
                open_word = True
            elif part:
                try:
                    tokens = shlex.split(part)
                except ValueError as error:
                    raise self.fail(element, f"args: {error}") from None
                if open_word and tokens and not part[0].isspace():
                    words[-1] += tokens.pop(0)
                words += tokens
                open_word = not part[-1].isspace() and (open_word or bool(words))
        return words

    def param(self, element: _Element, scope: dict[str, str]) -> list[str]:
        if "from" in element.attrs:
            if set(element.attrs) != {"from"}:
                raise self.fail(element, "<param from> takes no name, value or type")
            path = Path(self.substitute(element, element.attrs["from"], scope))
            if not path.is_file():
                raise self.fail(element, f"no parameter file {path}")
            return ["--params-file", str(path)]
        name = self.required(element, "name", scope)
        value = self.required(element, "value", scope)
        kind = element.attrs.get("type")
        try:
            if kind == "str":
                value = "'" + value.replace("'", "''") + "'"
            elif kind == "float":
                value = repr(float(value))
            elif kind == "int":
                value = str(int(value))
            elif kind == "bool":
                if value.lower() not in ("true", "false"):
                    raise ValueError(value)
                value = value.lower()
            elif kind is not None:
                raise self.fail(element, f"type={kind!r}: expected str, float, int or bool")
        except ValueError:
            raise self.fail(element, f"param {name}: {value!r} is not a {kind}") from None
        return ["-p", f"{name}:={value}"]

    def remap(self, element: _Element, scope: dict[str, str]) -> list[str]:
        return [
            "-r",
            f"{self.required(element, 'from', scope)}:={self.required(element, 'to', scope)}",
        ]
