"""Arm files (YAML) -> `ArmSpec`, strictly: every problem named with file, line and field.

The schema is documented key by key in docs/arm-files.md. Angles in the file are in its
`units` (deg or rad) and are converted to radians here; lengths are always metres.
Presets ship inside the package (`armctl.configs`, from the repository's configs/arms/).
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from armctl.config.arm import (DEFAULT_LINK_RADIUS, DEFAULT_MAX_ACCELERATION, GROUPS, PROTOCOLS, UNITS, units_hint,
                               AngleUnit, ArmSpec, BusSpec, ChainEntry, JointSpec, ServoSpec,
                               chain_problems, check_axis, check_choice, check_direction, check_limits,
                               check_link_radius, check_offset, check_positive, check_servo_id, check_speed,
                               check_travel, check_within)
from armctl.config.obstacles import read_clearance, read_obstacles
from armctl.config.yamltree import (INVALID, Converter, Mapping, Node, Problems, boolean, checked,
                                    choice, integer, number, numbers, sequence, text)
from armctl.config.yaml_reader import UnreadableFile, read_yaml
from armctl.errors import ConfigProblem
from armctl.resources import data_dir
from armctl.dynamixel.baud import baud_rates
from armctl.dynamixel.table import MODELS_BY_NAME

log = logging.getLogger(__name__)

PRESET_SUFFIX = ".yaml"
_FILE_UNITS = AngleUnit("", 1.0)  # shows a file's own numbers when its `units` is unusable


def load_arm(name_or_path: str | Path) -> ArmSpec:
    """Read and validate an arm file: a path, or a preset name ("armctl-4", see `find_arm`).

    Raises ConfigError whose `problems` list every problem in the file, each with the
    file, the 1-based line, the dotted field and what was expected.
    """
    path = find_arm(name_or_path)
    problems = Problems(str(path))
    spec = _read_arm(read_yaml(path), problems, path)
    problems.raise_if_any()
    return spec


def presets_dir() -> Path:
    """The folder of packaged arm presets (configs/arms/ of a source tree that was never installed)."""
    return data_dir("configs") / "arms"


def preset_names() -> tuple[str, ...]:
    """Names of the packaged arm presets, sorted ("armctl-4", "armctl-6", ...)."""
    return tuple(sorted(p.stem for p in presets_dir().glob(f"*{PRESET_SUFFIX}")))


def find_arm(name_or_path: str | Path) -> Path:
    """A preset name -> its packaged file; a path (has a folder or a .yaml/.yml suffix) -> itself.

    A bare name that is no preset but names an existing file is taken as that file;
    anything else is a ConfigError listing the presets.
    """
    text_form = str(name_or_path)
    given = Path(name_or_path)
    looks_like_path = isinstance(name_or_path, Path) or given.suffix in (".yaml", ".yml") or \
        len(given.parts) > 1
    if looks_like_path:
        return given
    preset = presets_dir() / f"{text_form}{PRESET_SUFFIX}"
    if _is_file(preset):
        return preset
    if _is_file(given):
        return given
    raise UnreadableFile(ConfigProblem(text_form, None, "", "no such arm file or preset; presets: "
                                       + ", ".join(preset_names())))


def _is_file(path: Path) -> bool:
    """Whether `path` is a file; False also where the name cannot be looked up (too long: Path.is_file
    raises OSError ENAMETOOLONG)."""
    try:
        return path.is_file()
    except OSError:
        return False


# -- the reader ----------------------------------------------------------------------


def _in_radians(convert: Converter, unit: AngleUnit) -> Converter:
    """`convert` (a number or a tuple of them, in the file's unit), then scaled to radians."""

    def run(node: Node, problems: Problems) -> Any:
        value = convert(node, problems)
        if value is INVALID:
            return INVALID
        return tuple(v * unit.radians for v in value) if isinstance(value, tuple) else value * unit.radians

    return run


def _valid(*values: Any) -> bool:
    return all(v is not INVALID for v in values)


def _read_arm(root: Node, problems: Problems, path: Path) -> ArmSpec | None:
    top = Mapping.of(root, problems)
    if top is None:
        return None
    name = top.required("name", text)
    description = top.optional("description", text, "")
    unit_name = top.required("units", choice(*UNITS))
    unit = UNITS.get(unit_name) if unit_name is not INVALID else None
    bus, baudrate = _read_bus(top.get("bus", required=False), problems)
    torque_off = top.optional("torque_off_on_exit", boolean, True)
    joints_node = top.get("joints", required=True)
    items = sequence(joints_node, problems, at_least=1, what="joint") if joints_node else []
    read = [_read_joint(item, problems, unit) for item in items]
    tool = top.required("tool", checked(numbers(3), check_offset))
    link_radius = top.optional("link_radius", checked(number, check_link_radius), DEFAULT_LINK_RADIUS)
    clearance = read_clearance(top.get("clearance", required=False), problems)
    obstacles = read_obstacles(top.get("obstacles", required=False), unit or _FILE_UNITS, problems)
    poses_node = top.get("poses", required=False)
    top.finish()

    for problem in chain_problems([entry for _, entry, _ in read], baudrate):
        problems.add(read[problem.joint][2].get(problem.field), problem.message,
                     field=f"{items[problem.joint].path}.{problem.field}")
    joints = [joint for joint, _, _ in read]
    poses = _read_poses(poses_node, problems, unit, joints)
    if len(problems) or not _valid(name, description, bus, torque_off, tool, link_radius, clearance) \
            or None in joints:
        return None
    return ArmSpec(name=name, joints=tuple(joints), tool=tool, bus=bus, source=path,
                   description=description, torque_off_on_exit=torque_off, link_radius=link_radius,
                   clearance=clearance, obstacles=obstacles, poses=poses, units=unit)


def _read_poses(node: Node | None, problems: Problems, unit: AngleUnit | None,
                joints: list[JointSpec | None]) -> dict[str, dict[str, float]]:
    """`poses:` NAME -> {JOINT: ANGLE} in the file's unit -> radians; each angle within its joint's
    limits (checked where the joint itself was read without problems)."""
    poses: dict[str, dict[str, float]] = {}
    top = Mapping.of(node, problems)
    if top is None:
        return poses
    known = {joint.name: joint for joint in joints if joint is not None}
    shown = unit or _FILE_UNITS
    for pose_name in top.keys():
        pose = Mapping.of(top.get(pose_name, required=True), problems)
        if pose is None:
            continue
        angles = {}
        for joint_name in pose.keys():
            where = pose.where(joint_name)
            angle = pose.required(joint_name, _in_radians(number, shown))
            if angle is INVALID:
                continue
            joint = known.get(joint_name)
            if joint is None:
                if len(known) == len(joints):  # every joint was read: the name is wrong, not the joint
                    problems.add(where, f"expected a joint of the arm ({', '.join(known)}), got {joint_name!r}")
                continue
            if unit is not None and problems.check(where, check_within, angle, joint.limits, unit):
                angles[joint_name] = angle
        if not pose.keys():
            problems.add(pose.node, "expected at least one JOINT: ANGLE")
        poses[pose_name] = angles
    return poses


def _read_bus(node: Node | None, problems: Problems) -> tuple[BusSpec | Any, int | None]:
    """The `bus` mapping: its spec (INVALID if wrong) and its baud rate (None if unusable)."""
    defaults = BusSpec()
    if node is None:
        return defaults, defaults.baudrate
    bus = Mapping.of(node, problems)
    if bus is None:
        return INVALID, None
    protocol = bus.optional("protocol", choice(*PROTOCOLS), defaults.protocol)
    baudrate = bus.optional("baudrate", checked(integer, lambda b: check_choice(b, baud_rates())),
                            defaults.baudrate)
    bus.finish()
    spec = BusSpec(protocol, baudrate) if _valid(protocol, baudrate) else INVALID
    return spec, baudrate if _valid(baudrate) else None


def _read_joint(node: Node, problems: Problems, unit: AngleUnit | None
                ) -> tuple[JointSpec | None, ChainEntry, dict[str, Node]]:
    """One item of `joints`: its spec (None if it had problems), chain entry, field nodes."""
    joint = Mapping.of(node, problems)
    if joint is None:
        return None, ChainEntry(None, None, None, None), {}
    before = len(problems)
    shown = unit or _FILE_UNITS  # raw numbers when units is unusable: only unit-free rules run

    name = joint.required("name", text)
    group = joint.required("group", choice(*GROUPS))
    axis = joint.required("axis", checked(numbers(3), check_axis))
    origin = joint.required("origin", checked(numbers(3), check_offset))
    limits = joint.required("limits", checked(_in_radians(numbers(2), shown),
                                              lambda v: check_limits(v, shown)))
    hint = units_hint([v / shown.radians for v in limits], shown, limits=True) if _valid(limits) and shown.name else ""
    if hint:
        log.warning("%s:%s: %s: %s", problems.file, joint.where("limits").line, joint.where("limits").path, hint)
    max_velocity = joint.required("max_velocity", checked(_in_radians(number, shown),
                                                          lambda v: check_positive(v, shown, "/s")))
    max_acceleration = joint.optional(
        "max_acceleration", checked(_in_radians(number, shown), lambda v: check_positive(v, shown, "/s^2")),
        DEFAULT_MAX_ACCELERATION)
    servo, servo_nodes = _read_servo(joint.get("servo", required=True), problems, shown)
    joint.finish()

    nodes = {key: joint.where(key) for key in ("name", "group", "limits", "max_velocity")}
    nodes.update({f"servo.{key}": value for key, value in servo_nodes.items()})
    entry = ChainEntry(
        name if _valid(name) else None, group if _valid(group) else None,
        servo.get("id") if _valid(servo.get("id", INVALID)) else None,
        servo.get("model") if _valid(servo.get("model", INVALID)) else None)

    spec = ServoSpec(**servo) if servo and _valid(*servo.values()) else None
    if spec is not None and unit is not None:  # rules that need the servo and true radians
        if _valid(max_velocity):
            problems.check(nodes["max_velocity"], check_speed, max_velocity, spec.model, unit)
        if _valid(limits):
            problems.check(nodes["limits"], check_travel, limits, spec, unit)
    values = (name, group, axis, origin, limits, max_velocity, max_acceleration)
    if len(problems) > before or spec is None or unit is None or not _valid(*values):
        return None, entry, nodes
    return JointSpec(name=name, group=group, axis=axis, origin=origin, limits=limits,
                     max_velocity=max_velocity, servo=spec, max_acceleration=max_acceleration), entry, nodes


def _read_servo(node: Node | None, problems: Problems, unit: AngleUnit
                ) -> tuple[dict[str, Any], dict[str, Node]]:
    """The `servo` mapping of a joint: ServoSpec keyword values (INVALID where wrong), nodes."""
    servo = Mapping.of(node, problems)
    if servo is None:
        return {}, {}
    values = {
        "id": servo.required("id", checked(integer, check_servo_id)),
        "model": servo.required("model", checked(text, lambda m: check_choice(m, tuple(MODELS_BY_NAME),
                                                                               "a servo model"))),
        "offset": servo.optional("offset", _in_radians(number, unit), 0.0),
        "direction": servo.optional("direction", checked(integer, check_direction), 1),
    }
    servo.finish()
    return values, {key: servo.where(key) for key in ("id", "model")}
