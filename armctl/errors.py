"""The exceptions and warnings armctl raises: one root, specific subclasses.

Messages say what was wrong, where, what was expected, and what to do next. Every error
pickles with its fields, so it can cross from a process of armctl's to another (the
virtual bus serves from one).
"""

from __future__ import annotations

from typing import NamedTuple


class ArmctlError(Exception):
    """Root of every error armctl raises on purpose."""


class InputError(ArmctlError, ValueError):
    """Numbers handed to an armctl function that it cannot work with (NaN, infinity, ...)."""


class QuaternionError(InputError):
    """A quaternion (or array of them) that cannot stand for a rotation: zero, NaN, inf."""


class ShapeError(InputError):
    """Array shapes that do not fit or do not broadcast; the message gives the shapes."""


class ConfigProblem(NamedTuple):
    """One problem in a config file: where it is and what is wrong."""

    file: str
    line: int | None  # 1-based; None when the problem has no single line
    field: str  # dotted path, e.g. "waypoints[3].shoulder.quat"; "" for the whole file
    message: str

    def __str__(self) -> str:
        where = f"{self.file}:{self.line}" if self.line is not None else self.file
        return f"{where}: {self.field}: {self.message}" if self.field else f"{where}: {self.message}"


class ConfigError(ArmctlError, ValueError):
    """Problems in an arm or waypoint file; `str()` gives one ``file:line: field: message`` a line."""

    def __init__(self, problems: ConfigProblem | list[ConfigProblem]):
        self.problems = [problems] if isinstance(problems, ConfigProblem) else list(problems)
        super().__init__("\n".join(str(p) for p in self.problems))

    def __reduce__(self):
        return type(self), (self.problems,)


class PlanningError(ArmctlError):
    """A motion that cannot be planned as asked (refused before any servo moves)."""


class UnreachableError(PlanningError):
    """A target outside the arm's workspace; `distance` [m] says by how much."""

    def __init__(self, message: str, distance: float = float("nan")):
        super().__init__(message)
        self.distance = distance

    def __reduce__(self):
        return type(self), (str(self), self.distance)


class JointLimitError(PlanningError):
    """A joint angle outside its limits; names the joint, the angle and the limit."""

    def __init__(self, message: str, joint: str = "", angle: float = float("nan"),
                 limit: tuple[float, float] = (float("nan"), float("nan"))):
        super().__init__(message)
        self.joint = joint
        self.angle = angle
        self.limit = limit

    def __reduce__(self):
        return type(self), (str(self), self.joint, self.angle, self.limit)


class HardwareError(ArmctlError):
    """A fault of the bus, a servo or the simulation; motion has been stopped."""


class SetupError(HardwareError):
    """A setup problem found before anything moved: a port that does not exist, is busy or may
    not be opened, a display or renderer that is missing. The command line exits 2 for it."""


class ServoError(HardwareError):
    """A servo reported a hardware error; carries its id and the decoded bit names."""

    def __init__(self, message: str, servo_id: int, bits: tuple[str, ...] = ()):
        super().__init__(message)
        self.servo_id = servo_id
        self.bits = bits

    def __reduce__(self):
        return type(self), (str(self), self.servo_id, self.bits)


class GimbalLockWarning(UserWarning):
    """Euler angles asked at a singularity: the third angle was set to 0."""
