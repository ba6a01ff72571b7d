"""YAML read as a tree of nodes that know their file, line and dotted field path.

For strict config parsers (arm files, waypoint files): every value is read through a
converter that records a `ConfigProblem` (file, 1-based line, field path, what was
expected) instead of raising, so one pass reports every problem in a file. Lines come
from PyYAML's node marks (`yaml.compose`), never from a plain `safe_load`.

Typical use::

    root = read_yaml(path)                     # (yaml_reader) ConfigError on a missing file or bad syntax
    problems = Problems(str(path))
    top = Mapping.of(root, problems)           # None (and a problem) unless a mapping
    name = top.required("name", text)          # value, or INVALID after recording a problem
    speed = top.optional("speed", checked(number, positive), default=1.0)
    top.finish()                               # every key nobody asked for: "unknown key"
    problems.raise_if_any()                    # ConfigError with all problems, by line

A converter is a callable ``(node, problems) -> value | INVALID``.

The file itself is read by `armctl.config.yaml_reader` (`read_yaml`, `parse_yaml`), within
fixed bounds. Numbers beyond MAX_MAGNITUDE are refused; a scalar that fails to construct
(`!!float x`, `2001-02-30`) is a value no converter accepts.
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import yaml

from armctl.errors import ConfigError, ConfigProblem


class _Invalid:
    """The value of a field that had a problem (already recorded)."""

    _instance = None

    def __new__(cls):
        if cls._instance is None:
            cls._instance = super().__new__(cls)
        return cls._instance

    def __repr__(self) -> str:
        return "INVALID"


INVALID: Any = _Invalid()

MAX_MAGNITUDE = 1e9  # a number (in its field's unit) is at most this large
_LONGEST_SHOWN = 40  # characters of a value quoted in a message
_CONSTRUCTOR = yaml.constructor.SafeConstructor()  # turns scalar nodes into values (one is enough)
# the tags of plain scalars (text, numbers, true/false, null), whose constructors return their value
_PLAIN_SCALARS = {f"tag:yaml.org,2002:{kind}": _CONSTRUCTOR.yaml_constructors[f"tag:yaml.org,2002:{kind}"]
                  for kind in ("str", "int", "float", "bool", "null")}


class _Tagged:
    """A scalar with a tag the safe loader does not know (`!thing 3`): no converter accepts it."""

    def __init__(self, tag: str):
        self.tag = tag

    def __repr__(self) -> str:
        return f"a value tagged {self.tag}"


class _Unreadable:
    """A scalar whose tag the safe loader knows but whose text it cannot construct
    (`!!float x`, the implicit timestamp `2001-02-30`): no converter accepts it."""

    def __init__(self, text: str, tag: str):
        self.text, self.kind = text, tag.rsplit(":", 1)[-1]

    def __repr__(self) -> str:
        hint = "; quote it to mean text" if self.kind == "timestamp" else ""  # `name: 2001-02-30`
        return f"{_shorten(repr(self.text))} (read as a {self.kind}, but not a valid one{hint})"


def _shorten(shown: str) -> str:
    """A value's text for a message, cut to _LONGEST_SHOWN characters."""
    if len(shown) <= _LONGEST_SHOWN:
        return shown
    return f"{shown[:_LONGEST_SHOWN - 10]}…{shown[-5:]} ({len(shown)} characters)"


@dataclass(frozen=True)
class Node:
    """One YAML node with where it sits: `path` is the dotted field ("joints[2].servo.id")."""

    yaml: yaml.Node
    path: str = ""

    @property
    def line(self) -> int:
        """1-based line where the node starts."""
        return self.yaml.start_mark.line + 1

    @property
    def is_mapping(self) -> bool:
        return isinstance(self.yaml, yaml.MappingNode)

    @property
    def is_sequence(self) -> bool:
        return isinstance(self.yaml, yaml.SequenceNode)

    @property
    def value(self) -> Any:
        """The Python value of a scalar (str, int, float, bool, None, date); None otherwise."""
        if not isinstance(self.yaml, yaml.ScalarNode):
            return None
        plain = _PLAIN_SCALARS.get(self.yaml.tag)
        try:
            if plain is not None:  # the constructor itself: construct_object's bookkeeping costs 3x as much
                return plain(_CONSTRUCTOR, self.yaml)
            return _CONSTRUCTOR.construct_object(self.yaml, deep=True)
        except yaml.constructor.ConstructorError:
            return _Tagged(self.yaml.tag)
        except (ValueError, TypeError, KeyError, IndexError, AttributeError, OverflowError):
            return _Unreadable(self.yaml.value, self.yaml.tag)  # PyYAML's constructors raise all of these
        finally:  # a scalar's value: nothing to keep for later (a failed one leaves it half-built)
            _CONSTRUCTOR.constructed_objects.pop(self.yaml, None)
            _CONSTRUCTOR.recursive_objects.pop(self.yaml, None)

    def describe(self) -> str:
        """What the node holds, for "got ..." in messages: 'abc', 12, true, null, a list of 2."""
        if self.is_mapping:
            return "a mapping"
        if self.is_sequence:
            return f"a list of {len(self.yaml.value)}"
        value = self.value
        if isinstance(value, bool):
            return "true" if value else "false"
        if value is None:
            return "nothing (null)"
        if isinstance(value, (_Tagged, _Unreadable)):
            return repr(value)
        return _shorten(repr(value) if isinstance(value, str) else str(value))

    def child(self, key: str | int, node: yaml.Node) -> Node:
        """A node below this one: `key` a mapping key or a list index."""
        if isinstance(key, int):
            return Node(node, f"{self.path}[{key}]")
        return Node(node, f"{self.path}.{key}" if self.path else key)

    def items(self) -> Iterator[Node]:
        """The items of a sequence node, with their paths."""
        for i, item in enumerate(self.yaml.value if self.is_sequence else ()):
            yield self.child(i, item)


class Problems:
    """The problems found in one file, raised together as one ConfigError."""

    def __init__(self, file: str):
        self.file = file
        self.found: list[ConfigProblem] = []

    def add(self, node: Node | None, message: str, field: str | None = None) -> Any:
        """Record a problem at `node` (its line and path unless `field` is given); returns INVALID."""
        line = node.line if node is not None else None
        path = field if field is not None else (node.path if node is not None else "")
        self.found.append(ConfigProblem(self.file, line, path, message))
        return INVALID

    def check(self, node: Node | None, rule: Callable[..., None], *args: Any) -> bool:
        """Run `rule(*args)`; its ValueError becomes a problem at `node`. True if it passed."""
        try:
            rule(*args)
        except ValueError as e:
            self.add(node, str(e))
            return False
        return True

    def expected(self, node: Node, what: str) -> Any:
        """Record "expected <what>, got <what the node holds>"; returns INVALID."""
        return self.add(node, f"expected {what}, got {node.describe()}")

    def __len__(self) -> int:
        return len(self.found)

    def raise_if_any(self) -> None:
        """ConfigError with every problem, in line order (problems without a line first)."""
        if self.found:
            raise ConfigError(sorted(self.found, key=lambda p: -1 if p.line is None else p.line))


class Mapping:
    """A YAML mapping read key by key; `finish()` reports the keys nobody asked for."""

    def __init__(self, node: Node, problems: Problems):
        self.node = node
        self.problems = problems
        self._values: dict[str, Node] = {}
        self._key_nodes: dict[str, Node] = {}
        self._asked: dict[str, None] = {}  # keys asked for, in order (an ordered set)
        own, merged = self._pairs(node.yaml)
        for key_node, value_node in own:
            key = Node(key_node, node.path).value if isinstance(key_node, yaml.ScalarNode) else None
            where = Node(key_node, node.path)
            if not isinstance(key, str):
                problems.add(where, f"expected text keys, got {where.describe()}",
                             field=node.path or "")
            elif key in self._values:
                problems.add(node.child(key, key_node),
                             f"duplicate key (first at line {self._key_nodes[key].line})")
            else:
                self._values[key] = node.child(key, value_node)
                self._key_nodes[key] = node.child(key, key_node)
        for key_node, value_node in merged:  # `<<: *anchor`: fills in keys not given here
            key = Node(key_node, node.path).value
            if isinstance(key, str) and key not in self._values:
                self._values[key] = node.child(key, value_node)
                self._key_nodes[key] = node.child(key, key_node)

    def _pairs(self, mapping: yaml.MappingNode) -> tuple[list, list]:
        """The mapping's own (key, value) node pairs, and those merged in by `<<` keys.

        Earlier merge sources win over later ones, as in YAML's merge-key type.
        """
        own, merged = [], []
        for key_node, value_node in mapping.value:
            if key_node.tag != "tag:yaml.org,2002:merge":
                own.append((key_node, value_node))
                continue
            sources = value_node.value if isinstance(value_node, yaml.SequenceNode) else [value_node]
            for source in sources:
                if isinstance(source, yaml.MappingNode):
                    inner_own, inner_merged = self._pairs(source)
                    merged.extend(inner_own + inner_merged)
                else:
                    self.problems.expected(Node(source, self.node.path), "a mapping to merge (<<)")
        return own, merged

    @classmethod
    def of(cls, node: Node | None, problems: Problems) -> Mapping | None:
        """`node` read as a mapping; None (after recording "expected a mapping") otherwise."""
        if node is None:
            return None
        if not node.is_mapping:
            problems.expected(node, "a mapping")
            return None
        return cls(node, problems)

    def get(self, key: str, *, required: bool) -> Node | None:
        """The value node under `key`; None if absent (a problem if `required`)."""
        self._asked.setdefault(key)
        found = self._values.get(key)
        if found is None and required:
            self.problems.add(self.node, "required key is missing", field=self._path(key))
        return found

    def keys(self) -> list[str]:
        """Every key the mapping holds (its own, then those merged in), in file order."""
        return list(self._values)

    def where(self, key: str) -> Node | None:
        """The value node under `key` (None if absent), for problems found after reading."""
        return self._values.get(key)

    def required(self, key: str, convert: Converter) -> Any:
        """The converted value under `key`, or INVALID (problem recorded) if absent or wrong."""
        found = self.get(key, required=True)
        return INVALID if found is None else convert(found, self.problems)

    def optional(self, key: str, convert: Converter, default: Any) -> Any:
        """The converted value under `key`, `default` if absent, INVALID if wrong."""
        found = self.get(key, required=False)
        return default if found is None else convert(found, self.problems)

    def finish(self) -> None:
        """Record "unknown key" for every key not asked for, naming the accepted ones."""
        for key, key_node in self._key_nodes.items():
            if key in self._asked:
                continue
            close = difflib.get_close_matches(key, list(self._asked), n=1)
            hint = f"did you mean {close[0]!r}? " if close else ""
            self.problems.add(key_node, f"unknown key; {hint}expected one of {', '.join(self._asked)}")

    def _path(self, key: str) -> str:
        return f"{self.node.path}.{key}" if self.node.path else key


Converter = Callable[[Node, Problems], Any]


# -- converters --------------------------------------------------------------------


def text(node: Node, problems: Problems) -> Any:
    """A non-empty string."""
    value = node.value
    if isinstance(value, str) and value.strip():
        return value
    return problems.expected(node, "a non-empty text")


def boolean(node: Node, problems: Problems) -> Any:
    """true or false."""
    value = node.value
    return value if isinstance(value, bool) else problems.expected(node, "true or false")


def _too_large(node: Node, problems: Problems) -> Any:
    return problems.add(node, f"too large: {node.describe()} (at most {MAX_MAGNITUDE:g} in magnitude)")


def integer(node: Node, problems: Problems) -> Any:
    """An integer (not a bool, not 3.0) within ±MAX_MAGNITUDE."""
    value = node.value
    if isinstance(value, int) and not isinstance(value, bool):
        return value if abs(value) <= MAX_MAGNITUDE else _too_large(node, problems)
    return problems.expected(node, "an integer")


# a float as YAML 1.2 writes it, which YAML 1.1 (PyYAML) reads as text when it has an exponent and
# no dot: `5e-3`, `1e6`
_EXPONENT_FORM = re.compile(r"[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)[eE][-+]?[0-9]+")


def number(node: Node, problems: Problems) -> Any:
    """A finite int or float within ±MAX_MAGNITUDE, as float; an unquoted `5e-3` is a number too."""
    value = node.value
    if isinstance(value, str) and not node.yaml.style and _EXPONENT_FORM.fullmatch(value):  # plain: None or ""
        value = float(value)
        if math.isinf(value):  # 1e999
            return _too_large(node, problems)
    if isinstance(value, (int, float)) and not isinstance(value, bool) and \
            not (isinstance(value, float) and not math.isfinite(value)):
        # ints compared as ints: a 400-digit one does not overflow
        return float(value) if abs(value) <= MAX_MAGNITUDE else _too_large(node, problems)
    return problems.expected(node, "a finite number")


def numbers(count: int) -> Converter:
    """A list of exactly `count` numbers -> tuple of floats."""

    def convert(node: Node, problems: Problems) -> Any:
        if not node.is_sequence:
            return problems.expected(node, f"a list of {count} numbers")
        items = list(node.items())
        if len(items) != count:
            return problems.add(node, f"expected {count} numbers, got {len(items)}")
        values = [number(item, problems) for item in items]
        return INVALID if INVALID in values else tuple(values)

    return convert


def choice(*options: Any) -> Converter:
    """One of `options` (compared by value and type: 2 and 2.0 match, true and 1 do not)."""

    def convert(node: Node, problems: Problems) -> Any:
        value = node.value
        for option in options:
            if value == option and isinstance(value, bool) == isinstance(option, bool) and \
                    isinstance(value, str) == isinstance(option, str):
                return option
        return problems.expected(node, "one of " + ", ".join(str(o) for o in options))

    return convert


def checked(convert: Converter, *rules: Callable[[Any], None]) -> Converter:
    """`convert`, then each rule on the value; a rule's ValueError becomes the node's problem."""

    def run(node: Node, problems: Problems) -> Any:
        value = convert(node, problems)
        if value is INVALID:
            return INVALID
        passed = all(problems.check(node, rule, value) for rule in rules)
        return value if passed else INVALID

    return run


def sequence(node: Node, problems: Problems, *, at_least: int = 0, what: str = "item") -> list[Node]:
    """The items of a list node; [] (after recording a problem) if not a list or too short."""
    if not node.is_sequence:
        problems.expected(node, f"a list of {what}s")
        return []
    items = list(node.items())
    if len(items) < at_least:
        problems.add(node, f"expected at least {at_least} {what}{'s' if at_least != 1 else ''}, "
                           f"got {len(items)}")
    return items
