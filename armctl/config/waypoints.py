"""Waypoint files: timed orientation (or tool-position) targets for the joint groups.

A waypoint file is read into a `WaypointFile`; quaternions are normalised (w, x, y, z)
and angles radians, whatever `units` the file used. What needs the arm (group names,
joint limits, reachability) is checked by the planner, `armctl.planning.planner.plan`, which
names the waypoint and its line. The format is documented in docs/waypoint-files.md.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from armctl import rotation
from armctl.config.arm import GROUPS, UNITS, AngleUnit, above_zero, at_least_zero
from armctl.config.obstacles import Obstacle, read_clearance, read_obstacles
from armctl.config.orientations import describe_forms, forms_present, hint_units, read_form
from armctl.config.yamltree import (
    INVALID, Mapping, Node, Problems, checked, choice, number, numbers, sequence, text,
)
from armctl.config.yaml_reader import parse_yaml_data, read_yaml
from armctl.errors import ConfigProblem
from armctl.trajectory.paths import INTERPOLATIONS
from armctl.trajectory.timing import EASINGS

log = logging.getLogger(__name__)

FRAMES = ("local", "world")  # a group target's frame: its parent link's, or the world (base) frame
MAX_WAYPOINTS = 100_000  # waypoints a file may list
_UNUSABLE_UNITS = AngleUnit("", 1.0)  # a file's own numbers, when its `units` is not one we know (a problem already)


@dataclass(frozen=True)
class GroupTarget:
    """What one group should reach at a waypoint."""

    orientation: np.ndarray  # (4,) unit quaternion, w x y z
    frame: str = "local"  # "local": relative to the group's parent link; "world"
    angle: float | None = None  # [rad] when a 1-joint group was given its angle directly
    line: int | None = None


@dataclass(frozen=True)
class ToolTarget:
    """A tool-point position target: inverse kinematics picks the group orientations."""

    position: np.ndarray  # (3,) [m] in the world (base) frame
    swivel: float | None = None  # [rad] redundant swivel angle about the shoulder-target line
    tool_pitch: float | None = None  # [rad] tool pitch for arms whose wrist pitch is redundant
    elbow: str = "up"  # "up" | "down"


@dataclass(frozen=True)
class JointPins:
    """A `joints:` target: joint name -> the angle [rad] it is pinned at; other joints keep theirs."""

    angles: dict[str, float]
    line: int | None = None


@dataclass(frozen=True)
class Waypoint:
    """One entry of `waypoints:`; `time` and `duration` are [s], at most one of them given."""

    index: int
    name: str
    line: int | None
    groups: dict[str, GroupTarget] = field(default_factory=dict)
    tool: ToolTarget | None = None
    joints: JointPins | None = None
    time: float | None = None  # absolute [s]
    duration: float | None = None  # [s] after the previous waypoint
    hold: float = 0.0  # [s] stay this long after arriving
    easing: str | None = None  # override for the segment that arrives here

    @property
    def label(self) -> str:
        """How messages name this waypoint: `waypoints[3] "lift"`."""
        return f'waypoints[{self.index}] "{self.name}"'


@dataclass(frozen=True)
class WaypointFile:
    """A whole waypoint file."""

    path: Path
    arm: str | None  # an arm file path (resolved against the waypoint file) or a preset name
    waypoints: tuple[Waypoint, ...]
    interpolation: str = "slerp"
    easing: str = "minimum-jerk"
    arm_line: int | None = None  # of `arm:`; without one, the file's first key (where a missing key is said)
    clearance: float | None = None  # [m] overrides the arm file's; None: the arm file's or the default
    obstacles: tuple[Obstacle, ...] = ()  # declared here, added to the arm file's

    def where(self, waypoint: Waypoint) -> str:
        """`file:line` of a waypoint, for messages."""
        return f"{self.path}:{waypoint.line}" if waypoint.line else str(self.path)


def load_waypoints(path: str | Path, data: bytes | None = None) -> WaypointFile:
    """Read and check a waypoint file; ConfigError listing every problem found. data: the file's
    bytes when they come from elsewhere (`armctl serve`: a client's file), `path` only naming it."""
    path = Path(path)
    root = read_yaml(path) if data is None else parse_yaml_data(data, str(path))
    problems = Problems(str(path))
    top = Mapping.of(root, problems)
    if top is None:
        problems.raise_if_any()
    arm_node = top.get("arm", required=False)
    arm = text(arm_node, problems) if arm_node is not None else None
    units = top.optional("units", choice(*UNITS), default="deg")
    unit = UNITS[units] if units is not INVALID else _UNUSABLE_UNITS
    interpolation = top.optional("interpolation", choice(*INTERPOLATIONS), default="slerp")
    easing = top.optional("easing", choice(*EASINGS), default="minimum-jerk")
    listed = top.get("waypoints", required=True)
    items = sequence(listed, problems, at_least=1, what="waypoint") if listed is not None else []
    if len(items) > MAX_WAYPOINTS:
        problems.add(listed, f"expected at most {MAX_WAYPOINTS} waypoints, got {len(items)}")
        items = []
    clearance = read_clearance(top.get("clearance", required=False), problems)
    obstacles = read_obstacles(top.get("obstacles", required=False), unit, problems)
    top.finish()
    waypoints = [_waypoint(i, node, unit, problems) for i, node in enumerate(items)]
    _check_times(waypoints, problems)
    if arm not in (None, INVALID) and "\0" in arm:
        arm = problems.add(arm_node, "the path contains a null byte")
    problems.raise_if_any()
    if arm is not None and _looks_like_path(arm):
        arm = str((path.parent / arm).resolve())
    return WaypointFile(path=path, arm=arm, waypoints=tuple(waypoints), interpolation=interpolation,
                        easing=easing, arm_line=(arm_node or top.node).line,
                        clearance=clearance, obstacles=obstacles)


def _looks_like_path(arm: str) -> bool:
    return "/" in arm or arm.endswith((".yaml", ".yml"))


def _waypoint(index: int, node: Node, unit: AngleUnit, problems: Problems) -> Waypoint:
    entry = Mapping.of(node, problems)
    if entry is None:
        return Waypoint(index=index, name=f"#{index}", line=node.line)
    name = entry.optional("name", text, default=f"#{index}")
    time = entry.optional("time", checked(number, at_least_zero("a time", " [s]")), default=None)
    duration = entry.optional("duration", checked(number, above_zero("a duration", " [s]")), default=None)
    hold = entry.optional("hold", checked(number, at_least_zero("a hold", " [s]")), default=0.0)
    easing = entry.optional("easing", choice(*EASINGS), default=None)
    groups = {}
    for group in GROUPS:
        found = entry.get(group, required=False)
        if found is not None:
            groups[group] = _group_target(found, unit, problems)
    tool_node = entry.get("tool", required=False)
    tool = _tool_target(tool_node, unit, problems) if tool_node is not None else None
    joints_node = entry.get("joints", required=False)
    joints = _joint_pins(joints_node, unit, problems) if joints_node is not None else None
    entry.finish()
    if time is not None and duration is not None and INVALID not in (time, duration):
        problems.add(node, "give either time or duration, not both", field=f"{node.path}.duration")
    if tool is not None and groups:
        problems.add(tool_node, f"a tool target sets every group; remove {', '.join(groups)} "
                                "or the tool target")
    if tool is not None and joints is not None:
        problems.add(joints_node, "a tool target sets every joint; remove joints or the tool target")
    if not groups and tool is None and joints is None and hold in (0.0, INVALID):
        problems.add(node, "a waypoint needs a group target (shoulder, elbow, wrist), a tool target, "
                           "a joints target, or a hold")
    return Waypoint(index=index, name=name if name is not INVALID else f"#{index}", line=node.line,
                    groups={k: v for k, v in groups.items() if v is not INVALID},
                    tool=tool if tool is not INVALID else None,
                    joints=joints if joints is not INVALID else None,
                    time=None if time is INVALID else time,
                    duration=None if duration is INVALID else duration,
                    hold=0.0 if hold is INVALID else hold, easing=None if easing is INVALID else easing)


def _group_target(node: Node, unit: AngleUnit, problems: Problems):
    spec = Mapping.of(node, problems)
    if spec is None:
        return INVALID
    forms = forms_present(spec, extra=("angle",))
    frame = spec.optional("frame", choice(*FRAMES), default="local")
    spec.get("seq", required=False)  # read by the euler form; asked here so finish() knows it
    if len(forms) != 1:
        spec.finish()
        got = ", ".join(forms) if forms else "none"
        return problems.add(node, f"expected exactly one of {describe_forms(('angle',))}; got {got}")
    angle = None
    if forms[0] == "angle":  # a 1-joint group's angle; the planner checks the group has one joint
        angle = spec.required("angle", number)
        hint_units(spec.where("angle"), (angle,), unit, problems)
        q = INVALID if angle is INVALID else rotation.IDENTITY
        angle = None if angle is INVALID else angle * unit.radians
    else:
        q = read_form(spec, forms[0], unit, problems)
    spec.finish()
    if q is INVALID or frame is INVALID:
        return INVALID
    return GroupTarget(orientation=q, frame=frame, angle=angle, line=node.line)


def _joint_pins(node: Node, unit: AngleUnit, problems: Problems):
    """`joints: {NAME: ANGLE, ...}` in the file's units; which names the arm has, the planner checks."""
    spec = Mapping.of(node, problems)
    if spec is None:
        return INVALID
    names = spec.keys()
    if not names:
        return problems.add(node, "expected at least one joint: {NAME: ANGLE, ...}")
    angles = {name: spec.required(name, number) for name in names}
    spec.finish()
    if INVALID in angles.values():
        return INVALID
    hint_units(node, list(angles.values()), unit, problems)
    return JointPins(angles={name: a * unit.radians for name, a in angles.items()}, line=node.line)


def _tool_target(node: Node, unit: AngleUnit, problems: Problems):
    if node.is_sequence:
        position = numbers(3)(node, problems)
        return INVALID if position is INVALID else ToolTarget(position=np.array(position))
    spec = Mapping.of(node, problems)
    if spec is None:
        return INVALID
    position = spec.required("position", numbers(3))
    swivel = spec.optional("swivel", number, default=None)
    pitch = spec.optional("tool_pitch", number, default=None)
    elbow = spec.optional("elbow", choice("up", "down"), default="up")
    spec.finish()
    if INVALID in (position, swivel, pitch, elbow):
        return INVALID
    return ToolTarget(position=np.array(position), elbow=elbow,
                      swivel=None if swivel is None else swivel * unit.radians,
                      tool_pitch=None if pitch is None else pitch * unit.radians)


def _check_times(waypoints: list[Waypoint], problems: Problems) -> None:
    """Absolute times must not go backwards; the first waypoint may only be at time 0."""
    last = None
    for wp in waypoints:
        if wp.time is not None:
            if last is not None and wp.time < last:
                problems.found.append(ConfigProblem(
                    problems.file, wp.line, f"waypoints[{wp.index}].time",
                    f"time {wp.time:g} s goes backwards (the previous waypoint is at {last:g} s or later)"))
            last = wp.time
        elif last is not None and wp.duration is not None:
            last = last + wp.duration
        if last is not None:
            last += wp.hold
