"""The arm description: joints in chain order, their servos, limits and the tool point.

Values are SI inside (radians, metres, seconds) whatever `units` the file used. Every
type checks its values on construction (ValueError naming the field); the same rules
give the arm-file parser (`armctl.config.arm_file`) its messages, with file and line.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import NamedTuple

import numpy as np

from armctl.dynamixel.baud import baud_rates
from armctl.dynamixel.codec import MAX_ID
from armctl.dynamixel.table import MODELS_BY_NAME
from armctl.dynamixel.units import radians_to_ticks

GROUPS = ("shoulder", "elbow", "wrist")
MAX_GROUP_JOINTS = 3  # a 3-joint group reaches every orientation; more would be redundant
SERVO_IDS = (0, MAX_ID)  # Protocol 2.0 ids; 253 is reserved, 254 is broadcast
PROTOCOLS = (2.0,)  # armctl speaks Dynamixel Protocol 2.0 only
DEFAULT_MAX_ACCELERATION = 20.0  # [rad/s^2] when the arm file gives none
DEFAULT_LINK_RADIUS = 0.012  # [m] a link capsule's radius when the arm file gives none
HOME = "home"  # the pose every arm has: all joints at 0 unless the arm file says otherwise
REST = "rest"  # where the arm can be let go without falling: no default (the presets give one)


class AngleUnit(NamedTuple):
    """An angle unit an arm file may use: its name and its size in radians."""

    name: str  # "deg" | "rad"
    radians: float  # one unit in [rad]

    def show(self, value: float, per: str = "") -> str:
        """`value` [rad, rad/s, ...] in this unit, e.g. "190 deg" or "3.3 rad/s"."""
        number = f"{value / self.radians:g}"
        return f"{number} {self.name}{per}" if self.name else number


RADIAN = AngleUnit("rad", 1.0)
DEGREE = AngleUnit("deg", math.pi / 180.0)
UNITS = {unit.name: unit for unit in (DEGREE, RADIAN)}


def units_hint(values, unit: AngleUnit, *, limits: bool = False) -> str:
    """A hint when angles written in `unit` look like the other unit's ("" otherwise): radians
    beyond a full turn look like degrees; joint `limits` within ±π written in degrees (a few
    degrees of travel) look like radians."""
    largest = max((abs(v) for v in values), default=0.0)
    if unit.name == "rad" and largest > 2.0 * math.pi:
        return f"{largest:g} rad is more than a full turn; did you mean units: deg?"
    if limits and unit.name == "deg" and 0.0 < largest <= math.pi:
        return f"limits of at most {largest:g} deg: did you mean units: rad?"
    return ""


# -- rules: each raises ValueError(what was expected, what it got) -------------------


def check_choice(value, choices: Sequence, what: str = "") -> None:
    """`value` must be one of `choices`; `what` names them in the message ("a servo model")."""
    if value not in choices:
        listed = ", ".join(str(c) for c in choices)
        raise ValueError(f"expected {what + ': ' if what else ''}one of {listed}, got {value!r}")


def at_least_zero(what: str, unit: str = ""):
    """The rule "value >= 0" for a quantity `what` ("a distance") in `unit` (" [m]")."""
    def rule(value: float) -> None:
        if value < 0:
            raise ValueError(f"expected {what} ≥ 0{unit}, got {value:g}")
    return rule


def above_zero(what: str, unit: str = ""):
    """The rule "value > 0" for a quantity `what` ("a length") in `unit` (" [m]")."""
    def rule(value: float) -> None:
        if not value > 0:
            raise ValueError(f"expected {what} > 0{unit}, got {value:g}")
    return rule


def check_servo_id(servo_id: int) -> None:
    low, high = SERVO_IDS
    if not low <= servo_id <= high:
        raise ValueError(f"expected an id in {low}..{high}, got {servo_id}")


def check_direction(direction: int) -> None:
    if direction not in (1, -1):
        raise ValueError(f"expected 1 or -1, got {direction}")


def check_axis(axis: np.ndarray) -> None:
    if not np.linalg.norm(axis) > 0:
        raise ValueError(f"expected a non-zero axis, got {_show_vector(axis)}")


MIN_LINK_RADIUS = 0.001  # [m] thinner links give the simulation masses and inertias it refuses
MAX_OFFSET = 5.0  # [m] per axis, a joint origin or the tool point: desk to lab-sized arms


def check_link_radius(radius: float) -> None:
    if not MIN_LINK_RADIUS <= radius <= 0.1:
        raise ValueError(f"expected a radius in metres, {MIN_LINK_RADIUS:g} <= r <= 0.1, got {radius:g}")


def check_offset(vector: np.ndarray) -> None:
    """A joint origin or the tool point [m]: each coordinate within +-MAX_OFFSET."""
    if not np.all(np.abs(vector) <= MAX_OFFSET):
        raise ValueError(f"expected metres within +-{MAX_OFFSET:g} m per axis, got {_show_vector(vector)}")


def check_limits(limits: tuple[float, float], unit: AngleUnit = RADIAN) -> None:
    lower, upper = limits
    if not lower < upper:
        raise ValueError(f"expected lower < upper, got [{unit.show(lower)}, {unit.show(upper)}]")


def check_positive(value: float, unit: AngleUnit = RADIAN, per: str = "") -> None:
    if not value > 0:
        raise ValueError(f"expected a positive number, got {unit.show(value, per)}")


def check_speed(max_velocity: float, model: str, unit: AngleUnit = RADIAN) -> None:
    """A joint's max_velocity [rad/s] must not pass its servo's no-load speed."""
    top = MODELS_BY_NAME[model].max_velocity
    if max_velocity > top:
        volts = MODELS_BY_NAME[model].nominal_voltage
        raise ValueError(f"expected at most {unit.show(top, '/s')} (the {model} no-load speed at "
                         f"{volts:g} V), got {unit.show(max_velocity, '/s')}")


def check_travel(limits: tuple[float, float], servo: ServoSpec, unit: AngleUnit = RADIAN) -> None:
    """Both limits [rad] must map to ticks inside the servo's position-mode range."""
    registers = MODELS_BY_NAME[servo.model].registers
    low, high = registers["Min_Position_Limit"].range[0], registers["Max_Position_Limit"].range[1]
    resolution = MODELS_BY_NAME[servo.model].resolution
    ticks = [radians_to_ticks(a, offset=servo.offset, direction=servo.direction, resolution=resolution)
             for a in limits]
    if not all(low <= t <= high for t in ticks):
        raise ValueError(
            f"expected limits the servo can reach (ticks {low}..{high}), got "
            f"[{unit.show(limits[0])}, {unit.show(limits[1])}] -> ticks {ticks[0]}..{ticks[1]} "
            f"with offset {unit.show(servo.offset)}, direction {servo.direction}")


def check_pose_angle(joint: str, angle: float, arm: ArmSpec, unit: AngleUnit = RADIAN) -> None:
    """A pose's angle [rad] of `joint` must be within that joint's limits."""
    if joint not in arm.joint_names:
        raise ValueError(f"expected a joint of the arm ({', '.join(arm.joint_names)}), got {joint!r}")
    check_within(angle, arm.joint(joint).limits, unit)


def check_within(angle: float, limits: tuple[float, float], unit: AngleUnit = RADIAN) -> None:
    """An angle [rad] must be within `limits` [rad]."""
    lower, upper = limits
    if not lower <= angle <= upper:
        raise ValueError(f"expected an angle within the limits [{unit.show(lower)}, {unit.show(upper)}], "
                         f"got {unit.show(angle)}")


def _show_vector(v) -> str:
    return "[" + ", ".join(f"{x:g}" for x in v) + "]"


def _frozen_vector(value, size: int, what: str) -> np.ndarray:
    array = np.array(value, dtype=float)
    if array.shape != (size,):
        raise ValueError(f"{what}: expected {size} numbers, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{what}: expected finite numbers, got {_show_vector(array)}")
    array.setflags(write=False)
    return array


class _ValueEquality:
    """Equality and hash by field values, numpy arrays compared by their numbers."""

    def _key(self) -> tuple:
        values = (getattr(self, f.name) for f in fields(self))
        return tuple(tuple(v.tolist()) if isinstance(v, np.ndarray) else v for v in values)

    def __eq__(self, other) -> bool:
        return type(other) is type(self) and self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())


def _apply(what: str, rule, *args) -> None:
    """Run `rule(*args)`; prefix its ValueError with `what` (the field it checks)."""
    try:
        rule(*args)
    except ValueError as e:
        raise ValueError(f"{what}: {e}") from None


# -- the types -------------------------------------------------------------------------


@dataclass(frozen=True)
class ServoSpec:
    """The servo that drives one joint."""

    id: int  # bus id, 0..252
    model: str  # e.g. "XM430-W350", a key of armctl.dynamixel.table.MODELS_BY_NAME
    offset: float = 0.0  # [rad] joint angle 0 sits at the centre tick plus this offset
    direction: int = 1  # +1, or -1 to mirror the servo's sense

    def __post_init__(self):
        _apply(f"servo {self.id} id", check_servo_id, self.id)
        _apply(f"servo {self.id} model", check_choice, self.model, tuple(MODELS_BY_NAME), "a servo model")
        _apply(f"servo {self.id} direction", check_direction, self.direction)
        if not math.isfinite(self.offset):
            raise ValueError(f"servo {self.id} offset: expected a finite number, got {self.offset}")


@dataclass(frozen=True, eq=False)
class JointSpec(_ValueEquality):
    """One revolute joint; frames are those of the parent link at zero angle."""

    name: str
    group: str  # one of GROUPS
    axis: np.ndarray  # (3,) unit axis in the parent link frame
    origin: np.ndarray  # (3,) joint position in the parent link frame [m]
    limits: tuple[float, float]  # [rad] (lower, upper)
    max_velocity: float  # [rad/s]
    servo: ServoSpec
    max_acceleration: float = DEFAULT_MAX_ACCELERATION  # [rad/s^2]

    def __post_init__(self):
        what = f"joint {self.name}"
        axis = _frozen_vector(self.axis, 3, f"{what} axis")
        _apply(f"{what} axis", check_axis, axis)
        object.__setattr__(self, "axis", _frozen_vector(axis / np.linalg.norm(axis), 3, "axis"))
        object.__setattr__(self, "origin", _frozen_vector(self.origin, 3, f"{what} origin"))
        _apply(f"{what} origin", check_offset, self.origin)
        limits = _frozen_vector(self.limits, 2, f"{what} limits")
        object.__setattr__(self, "limits", (float(limits[0]), float(limits[1])))
        _apply(f"{what} group", check_choice, self.group, GROUPS)
        _apply(f"{what} limits", check_limits, self.limits)
        _apply(f"{what} max_velocity", check_positive, self.max_velocity, RADIAN, "/s")
        _apply(f"{what} max_acceleration", check_positive, self.max_acceleration, RADIAN, "/s^2")
        _apply(f"{what} max_velocity", check_speed, self.max_velocity, self.servo.model)
        _apply(f"{what} limits", check_travel, self.limits, self.servo)


@dataclass(frozen=True)
class BusSpec:
    """How the servos are reached."""

    protocol: float = 2.0
    baudrate: int = 1_000_000  # [bit/s]

    def __post_init__(self):
        _apply("bus protocol", check_choice, self.protocol, PROTOCOLS)
        _apply("bus baudrate", check_choice, self.baudrate, baud_rates())


class ChainEntry(NamedTuple):
    """What the chain checks need of one joint; None where the file's value was unusable."""

    name: str | None
    group: str | None
    servo_id: int | None
    model: str | None


class ChainProblem(NamedTuple):
    """A problem between joints: which joint, which of its fields, what is wrong."""

    joint: int  # index in the chain
    field: str  # "name", "group", "servo.id" or "servo.model"
    message: str


def chain_problems(entries: Sequence[ChainEntry], baudrate: int | None) -> list[ChainProblem]:
    """Every problem of the chain as a whole: duplicates, groups, baud rates the servos lack."""
    problems: list[ChainProblem] = []
    first_name: dict[str, int] = {}
    first_id: dict[int, int] = {}
    group_size: dict[str, int] = {}
    previous: tuple[int, ChainEntry] | None = None  # the last joint with a usable group
    for i, entry in enumerate(entries):
        if entry.name is not None:
            if entry.name in first_name:
                problems.append(ChainProblem(i, "name", f"duplicate joint name {entry.name!r} "
                                                        f"(also joints[{first_name[entry.name]}])"))
            first_name.setdefault(entry.name, i)
        if entry.servo_id is not None:
            if entry.servo_id in first_id:
                problems.append(ChainProblem(i, "servo.id", f"duplicate servo id {entry.servo_id} "
                                                            f"(also joints[{first_id[entry.servo_id]}])"))
            first_id.setdefault(entry.servo_id, i)
        if entry.group is not None:
            if entry.group in group_size and previous is not None and previous[1].group != entry.group:
                j, other = previous
                problems.append(ChainProblem(i, "group", f"expected the joints of group {entry.group!r} "
                                                         f"to be contiguous in the chain, but joints[{j}] "
                                                         f"({other.name}) is in group {other.group!r}"))
            group_size[entry.group] = group_size.get(entry.group, 0) + 1
            if group_size[entry.group] == MAX_GROUP_JOINTS + 1:
                problems.append(ChainProblem(i, "group", f"expected at most {MAX_GROUP_JOINTS} joints "
                                                         f"in group {entry.group!r}, this is the "
                                                         f"{MAX_GROUP_JOINTS + 1}th"))
            previous = (i, entry)
        if entry.model in MODELS_BY_NAME and baudrate is not None:
            usable = baud_rates([MODELS_BY_NAME[entry.model]])
            if baudrate not in usable:
                problems.append(ChainProblem(i, "servo.model", f"{entry.model} cannot run at {baudrate} baud; "
                                                               f"it can run at {', '.join(map(str, usable))}"))
    return problems


@dataclass(frozen=True, eq=False)
class ArmSpec(_ValueEquality):
    """A whole arm as one arm file describes it."""

    name: str
    joints: tuple[JointSpec, ...]  # chain order, base first
    tool: np.ndarray  # (3,) tool point in the last link's frame [m]
    bus: BusSpec = field(default_factory=BusSpec)
    source: Path | None = None  # the file it was read from
    description: str = ""  # free text for people
    torque_off_on_exit: bool = True  # False: servos keep holding when armctl exits
    link_radius: float = DEFAULT_LINK_RADIUS  # [m] of the capsule from each joint to the next
    clearance: float | None = None  # [m] kept from table, self and obstacles; None: the default
    obstacles: tuple = ()  # config.obstacles.Obstacle, declared in the arm file
    # named poses: ((name, ((joint, angle [rad]), ...)), ...); a pose may name some joints only
    poses: tuple[tuple[str, tuple[tuple[str, float], ...]], ...] = ()
    units: AngleUnit = RADIAN  # the unit the file wrote its angles in (how commands show them)

    def __post_init__(self):
        object.__setattr__(self, "joints", tuple(self.joints))
        object.__setattr__(self, "tool", _frozen_vector(self.tool, 3, "tool"))
        _apply("tool", check_offset, self.tool)
        object.__setattr__(self, "obstacles", tuple(self.obstacles))
        object.__setattr__(self, "poses", tuple((name, tuple((j, float(a)) for j, a in dict(angles).items()))
                                                for name, angles in dict(self.poses).items()))
        _apply("link_radius", check_link_radius, self.link_radius)
        if not self.joints:
            raise ValueError("joints: expected at least one joint")
        for name, angles in self.poses:
            for joint, angle in angles:
                _apply(f"poses.{name}.{joint}", check_pose_angle, joint, angle, self)
        entries = [ChainEntry(j.name, j.group, j.servo.id, j.servo.model) for j in self.joints]
        problems = chain_problems(entries, self.bus.baudrate)
        if problems:
            raise ValueError("\n".join(
                f"joints[{p.joint}].{p.field}: {p.message}" for p in problems))

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @property
    def servo_ids(self) -> tuple[int, ...]:
        """Bus ids in chain order."""
        return tuple(j.servo.id for j in self.joints)

    @property
    def limits(self) -> np.ndarray:
        """(n, 2) joint limits [rad], chain order: column 0 lower, column 1 upper."""
        return np.array([j.limits for j in self.joints], dtype=float)

    @property
    def max_velocities(self) -> np.ndarray:
        """(n,) [rad/s], chain order."""
        return np.array([j.max_velocity for j in self.joints], dtype=float)

    @property
    def max_accelerations(self) -> np.ndarray:
        """(n,) [rad/s^2], chain order."""
        return np.array([j.max_acceleration for j in self.joints], dtype=float)

    @property
    def groups(self) -> dict[str, tuple[JointSpec, ...]]:
        """Group name -> its joints, in chain order; groups in the order they appear."""
        out: dict[str, list[JointSpec]] = {}
        for joint in self.joints:
            out.setdefault(joint.group, []).append(joint)
        return {name: tuple(joints) for name, joints in out.items()}

    @property
    def pose_names(self) -> tuple[str, ...]:
        """The named poses: `home` first, then the file's in its order."""
        return (HOME, *(name for name, _ in self.poses if name != HOME))

    def pose(self, name: str) -> dict[str, float]:
        """Joint -> angle [rad] of the pose `name` (`home`: every joint at 0 unless the file says);
        KeyError listing the poses otherwise."""
        angles = dict(self.poses).get(name)
        if angles is not None:
            return dict(angles)
        if name == HOME:
            return {joint: 0.0 for joint in self.joint_names}
        raise KeyError(f"arm {self.name} has no pose {name!r}; it has: {', '.join(self.pose_names)}"
                       + ("" if name != REST else f" (add `{REST}:` under `poses:` in the arm file)"))

    def joint(self, name: str) -> JointSpec:
        """The joint called `name`; KeyError listing the joint names otherwise."""
        for joint in self.joints:
            if joint.name == name:
                return joint
        raise KeyError(f"arm {self.name} has no joint {name!r}; it has: {', '.join(self.joint_names)}")

