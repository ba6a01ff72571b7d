"""An arm file's text with some of its joints' `servo` values replaced: every other byte kept.

`armctl calibrate` writes new offsets and directions this way. The edit is driven by the YAML
nodes' character spans (`armctl.config.yaml_reader.parse_yaml`): a value present is replaced in
place, a key missing is added to its `servo` mapping — `, key: value` before the closing brace
of a flow mapping (`{id: 1, model: XM430-W350}`), a line of its own, at the keys' indentation,
after the last key of a block mapping. Comments, spacing, quoting and line endings of
everything else stay as they were.
"""

from __future__ import annotations

from collections.abc import Mapping as MappingType

import yaml

from armctl.config.yaml_reader import parse_yaml
from armctl.config.yamltree import Mapping, Problems, text
from armctl.errors import ConfigError, ConfigProblem


def rewrite_servos(source: str, file: str, changes: MappingType[str, MappingType[str, str]]) -> str:
    """`source` (an arm file's text) with changes {joint name: {servo key: value text}} applied.

    ConfigError naming the file for a joint the file lacks, or a servo mapping that is not
    written out in the joint itself (an alias shared by several joints cannot be edited for one).
    """
    root = parse_yaml(source, file)
    problems = Problems(file)
    top = Mapping.of(root, problems)
    joints = top.get("joints", required=True) if top is not None else None
    servos = {}
    for item in joints.items() if joints is not None else ():
        entry = Mapping.of(item, problems)
        name = entry.required("name", text) if entry is not None else None
        servo = entry.get("servo", required=True) if entry is not None else None
        if isinstance(name, str) and servo is not None and servo.is_mapping:
            servos[name] = servo
    problems.raise_if_any()
    missing = [name for name in changes if name not in servos]
    if missing:
        raise ConfigError(ConfigProblem(file, None, "joints", f"no joint {missing[0]!r} to rewrite"))
    seen: dict[int, str] = {}
    edits: list[tuple[int, int, str]] = []  # (start, end, replacement) character spans of `source`
    for name, values in changes.items():
        node = servos[name].yaml
        if id(node) in seen:
            raise ConfigError(ConfigProblem(file, servos[name].line, f"{servos[name].path}",
                                            f"the servo mapping of {name} is shared with {seen[id(node)]} "
                                            "(a YAML alias); write it out for each joint to rewrite it"))
        seen[id(node)] = name
        edits += _edits(source, node, values)
    for start, end, replacement in sorted(edits, reverse=True):
        source = source[:start] + replacement + source[end:]
    return source


def _edits(source: str, mapping: yaml.MappingNode, values: MappingType[str, str]) -> list[tuple[int, int, str]]:
    """The span edits that give `mapping` these values: in place where a key exists, else added."""
    present = {key.value: value for key, value in mapping.value if isinstance(key, yaml.ScalarNode)}
    edits, added = [], []
    for key, value in values.items():
        if key in present:
            node = present[key]
            edits.append((node.start_mark.index, node.end_mark.index, value))
        else:
            added.append((key, value))
    if not added:
        return edits
    if mapping.flow_style:  # `{a: 1, b: 2}`: before the closing brace, after the last value
        after = mapping.value[-1][1].end_mark.index if mapping.value else mapping.start_mark.index + 1
        joined = "".join(f", {key}: {value}" for key, value in added)
        return edits + [(after, after, joined if mapping.value else joined[2:])]
    first_key = mapping.value[0][0]
    indent = " " * first_key.start_mark.column
    last_end = mapping.value[-1][1].end_mark.index
    line_end = source.find("\n", last_end)
    newline = "\r\n" if line_end > 0 and source[line_end - 1] == "\r" else "\n"
    at = len(source) if line_end < 0 else line_end + 1
    lines = "".join(f"{indent}{key}: {value}{newline}" for key, value in added)
    return edits + [(at, at, lines if line_end >= 0 else newline + lines)]
