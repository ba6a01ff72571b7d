"""A YAML config file read within fixed bounds, to the root `Node` of `armctl.config.yamltree`.

Hostile files cannot crash, hang or exhaust the reader: it refuses, each with its line where
there is one, a file over MAX_FILE_BYTES, one that is not a regular file, bytes that are not
UTF-8, characters YAML cannot hold, nesting deeper than MAX_DEPTH, and aliases (and `<<`
merges) that add more than MAX_NODES nodes when expanded or refer to themselves. Syntax errors
are said as PyYAML's Python parser words them, with their line.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

import yaml

from armctl.config.yamltree import Node
from armctl.errors import ConfigError, ConfigProblem

MAX_FILE_BYTES = 10 * 2 ** 20  # a config file is at most 10 MiB
MAX_DEPTH = 64  # nested lists and mappings, aliases expanded
MAX_NODES = 100_000  # nodes that aliases and merges may add when expanded


class UnreadableFile(ConfigError):
    """A config file that cannot be read at all (missing, not a regular file, too large, a path
    with a null byte): the problem is its path's, so whoever named the path may say where."""


class _Refused(Exception):
    """A bound of the reader exceeded at a mark (a node's start)."""

    def __init__(self, mark, message: str):
        super().__init__(message)
        self.mark = mark


_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml's composer: ~14x faster on a big file


def _children(node: yaml.Node) -> list[yaml.Node]:
    if isinstance(node, yaml.SequenceNode):
        return node.value
    if isinstance(node, yaml.MappingNode):
        return [part for pair in node.value for part in pair]
    return []


def _check_depth(root: yaml.Node) -> None:
    """_Refused where nesting passes MAX_DEPTH, in a tree (a document without aliases)."""
    stack = [(root, 1)]
    while stack:
        node, depth = stack.pop()
        if depth > MAX_DEPTH:
            raise _Refused(node.start_mark, f"nested deeper than {MAX_DEPTH} levels")
        if not isinstance(node, yaml.ScalarNode):
            stack.extend((child, depth + 1) for child in _children(node))


def _check_bounds(root: yaml.Node) -> None:
    """_Refused where nesting passes MAX_DEPTH or aliases add more than MAX_NODES nodes, both
    counted with aliases expanded, or an alias is inside the node it names (a cycle). An
    iterative walk over the composed graph, each node once: no recursion, no expansion."""
    done: dict[int, tuple[int, int]] = {}  # id(node) -> (nodes, height), aliases expanded
    open_ = set()  # the nodes on the path from the root
    stack = [(root, False)]
    while stack:
        node, finishing = stack.pop()
        key = id(node)
        if finishing:
            counted = [done[id(child)] for child in _children(node)]
            size, height = 1 + sum(n for n, _ in counted), 1 + max((h for _, h in counted), default=0)
            open_.discard(key)
            if height > MAX_DEPTH:
                raise _Refused(node.start_mark, f"nested deeper than {MAX_DEPTH} levels (an alias counts as "
                                                "the node it names)")
            if size - len(done) > MAX_NODES:  # more than all nodes written so far: aliases add the rest
                raise _Refused(node.start_mark, f"aliases or merges here add more than {MAX_NODES} nodes when "
                                                f"expanded (at most {MAX_NODES})")
            done[key] = (size, height)
        elif key in open_:
            raise _Refused(node.start_mark, f"an alias is inside the node it names (a recursive alias, "
                                            f"anchored at line {node.start_mark.line + 1})")
        elif key not in done:
            open_.add(key)
            stack.append((node, True))
            stack.extend((child, False) for child in _children(node) if id(child) not in done)


def parse_yaml(text: str, file: str) -> Node:
    """YAML text -> its root node; ConfigError (one problem, with its line) on bad syntax or a
    bound exceeded (see the module's docstring)."""
    try:
        root = yaml.compose(text, Loader=_LOADER)
        if root is not None:  # without an alias (`*name`) the graph is a tree: only its depth can be too much
            (_check_bounds if "*" in text else _check_depth)(root)
    except RecursionError:  # PyYAML's pure-Python composer, without libyaml, on very deep nesting
        raise ConfigError(ConfigProblem(file, None, "", f"nested deeper than {MAX_DEPTH} levels (far deeper)")) \
            from None
    except _Refused as e:
        raise ConfigError(ConfigProblem(file, e.mark.line + 1, "", str(e))) from None
    except yaml.reader.ReaderError as e:  # a character YAML cannot hold: its line, counted up to it
        line = text.count("\n", 0, e.position) + 1
        raise ConfigError(ConfigProblem(file, line, "", f"character #x{e.character:04x} is not allowed in YAML "
                                                         "(not printable text)")) from None
    except yaml.MarkedYAMLError as e:
        raise ConfigError(ConfigProblem(file, *_syntax_error(_in_python_words(text, e)))) from None
    except yaml.YAMLError as e:
        raise ConfigError(ConfigProblem(file, None, "", f"YAML error: {e}")) from None
    if root is None:
        raise ConfigError(ConfigProblem(file, None, "", "the file is empty"))
    return Node(root)


def _in_python_words(text: str, error: yaml.MarkedYAMLError) -> yaml.MarkedYAMLError:
    """The same syntax error as PyYAML's Python parser words it (it names the undefined alias and
    the token found); libyaml's own where the Python parser cannot get there (deep nesting)."""
    if _LOADER is yaml.SafeLoader:
        return error
    try:
        yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.MarkedYAMLError as worded:
        return worded
    except (RecursionError, yaml.YAMLError):
        pass
    return error


def _syntax_error(error: yaml.MarkedYAMLError) -> tuple[int | None, str, str]:
    """(line, field, message) of a YAML syntax error."""
    mark = error.problem_mark or error.context_mark
    detail = error.problem or error.context or "unreadable"
    if error.context and error.problem:
        since = f" started at line {error.context_mark.line + 1}" if error.context_mark else ""
        detail += f" ({error.context}{since})"
    return (mark.line + 1 if mark is not None else None), "", f"YAML syntax error: {detail}"


def read_yaml(path: str | Path) -> Node:
    """A YAML file -> its root node; UnreadableFile if it cannot be read, ConfigError if it
    is not UTF-8 or cannot be parsed."""
    file = str(path)

    def unreadable(reason: str) -> UnreadableFile:
        return UnreadableFile(ConfigProblem(file, None, "", f"cannot read the file: {reason}"))

    if "\0" in file:
        raise unreadable("its name contains a null byte")
    try:
        mode = os.stat(path).st_mode
        if not stat.S_ISREG(mode):  # a device (/dev/zero), a directory, a FIFO that would block
            raise unreadable("not a regular file")
        with open(path, "rb") as stream:
            data = stream.read(MAX_FILE_BYTES + 1)
    except OSError as e:
        raise unreadable(e.strerror or str(e)) from None
    return parse_yaml_data(data, file)


def parse_yaml_data(data: bytes, file: str) -> Node:
    """The root node of a YAML file's bytes `data`, named `file` in the errors (the checks of
    `read_yaml` after the read: size, UTF-8, syntax); for a file's text that came from elsewhere."""
    if len(data) > MAX_FILE_BYTES:
        too_large = f"larger than {MAX_FILE_BYTES // 2 ** 20} MiB (a config file is at most that)"
        raise UnreadableFile(ConfigProblem(file, None, "", f"cannot read the file: {too_large}"))
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        line = data.count(b"\n", 0, e.start) + 1
        column = e.start - (data.rfind(b"\n", 0, e.start) + 1) + 1
        raise ConfigError(ConfigProblem(file, line, "", f"not UTF-8 text: byte 0x{data[e.start]:02x} at column "
                                                        f"{column} cannot be decoded")) from None
    return parse_yaml(text, file)
