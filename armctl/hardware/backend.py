"""The contract every backend keeps, and the base class that keeps it for them.

Joint order is the arm file's chain order; positions in [rad], velocities in [rad/s],
efforts in [N m], times in [s] on the backend's own clock.

Lifecycle: ``connect()`` -> ``enable()`` -> cycles of ``command`` / ``wait_until`` /
``read`` -> ``disable()`` -> ``close()``. As a context manager a backend connects on entry
unless already connected (so a caller may connect first, read the present position, then
hand it on) and closes on every exit; ``close`` applies the backend's torque policy and is
safe to call twice.

What each call may raise, the same for every backend (`BackendBase` checks the inputs, so a
subclass cannot differ):

- any call but ``connect``, ``close`` and ``now`` before ``connect``: HardwareError "... is not
  connected"; ``connect`` on a connected backend: HardwareError "... is already connected";
- ``enable(joints)`` / ``disable(joints)``: joints is None (all), one joint name, or names;
  an unknown name is an InputError listing the arm's joints, and nothing is switched;
- ``command(positions)``: ShapeError unless (n,); JointLimitError for a NaN, an infinity or an
  angle outside the joint's limits, naming the joint, and nothing moves;
- ``wait_until(t)``: InputError unless t is finite;
- faults of the bus, a servo or the simulation: HardwareError (ServoError for a servo's
  hardware error), with motion stopped.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np

from armctl.config.arm import ArmSpec
from armctl.errors import HardwareError, InputError, JointLimitError, ShapeError

LIMIT_SLACK = 1e-9  # [rad] a command this far past a limit is round-off, not a violation


class JointState(NamedTuple):
    """What a backend reads back in one cycle: float arrays (n,) in chain order."""

    time: float  # [s] backend clock (simulation time, or monotonic wall time)
    position: np.ndarray  # (n,) [rad]
    velocity: np.ndarray  # (n,) [rad/s]
    effort: np.ndarray  # (n,) [N m]; NaN where the backend cannot tell. MuJoCo: actuator force;
    # Dynamixel: Present_Current x stall torque / stall current (a linear estimate), or
    # Present_Load x stall torque on models that report load (XL430, XC430)


@runtime_checkable
class Backend(Protocol):
    """A set of joints that can be commanded and read (see the module docstring)."""

    joint_names: tuple[str, ...]

    def connect(self) -> None: ...

    def enable(self, joints: Sequence[str] | str | None = None) -> None:
        """Torque on, holding the present position; all joints, or the named ones."""

    def disable(self, joints: Sequence[str] | str | None = None) -> None:
        """Torque off: the joints go limp; all joints, or the named ones."""

    def read(self) -> JointState: ...

    def command(self, positions: np.ndarray) -> None:
        """Goal positions (n,) [rad]."""

    def now(self) -> float:
        """The backend clock [s]."""

    def wait_until(self, t: float) -> None:
        """Return when the backend clock reaches `t` [s]: simulation steps, hardware sleeps."""

    def close(self) -> None: ...

    def __enter__(self) -> Backend: ...

    def __exit__(self, *exc) -> None: ...


class BackendBase(ABC):
    """The part of a backend that is the same everywhere: the arm's joints, checked inputs,
    the lifecycle and the context manager. A backend implements the underscored methods;
    the public ones check the inputs and the connection first (see the module docstring).
    """

    def __init__(self, arm: ArmSpec):
        if not isinstance(arm, ArmSpec):
            raise InputError(f"a backend needs an ArmSpec (armctl.load_arm), got {type(arm).__name__}")
        self.arm = arm
        self.joint_names: tuple[str, ...] = arm.joint_names
        limits = arm.limits
        self.lower, self.upper = limits[:, 0].copy(), limits[:, 1].copy()  # [rad]
        # the bounds a command is checked against, as floats: a loop over a few floats is
        # several times faster than numpy on arrays this small, and this runs every cycle
        self._bounds = tuple(zip((self.lower - LIMIT_SLACK).tolist(), (self.upper + LIMIT_SLACK).tolist()))

    # -- what each backend implements ------------------------------------------------------

    @property
    @abstractmethod
    def connected(self) -> bool:
        """True between a successful `connect` and `close`."""

    @property
    @abstractmethod
    def label(self) -> str:
        """How messages name this backend: "simulation of armctl-4", "the servos on /dev/ttyUSB0"."""

    @abstractmethod
    def _connect(self) -> None: ...

    @abstractmethod
    def _close(self) -> None:
        """Apply the torque policy and release everything; only called while connected."""

    @abstractmethod
    def _enable(self, indices: list[int]) -> None: ...

    @abstractmethod
    def _disable(self, indices: list[int]) -> None: ...

    @abstractmethod
    def _read(self) -> JointState: ...

    @abstractmethod
    def _command(self, positions: np.ndarray) -> None:
        """Goal positions (n,) [rad], already checked to be finite and within the limits."""

    @abstractmethod
    def _wait_until(self, t: float) -> None: ...

    @abstractmethod
    def now(self) -> float:
        """The backend clock [s]."""

    # -- the contract --------------------------------------------------------------------

    def connect(self) -> None:
        """Open the bus or build the simulation; the joints start with torque off (Dynamixel servos that
        were left holding and need no EEPROM change keep holding: `enable` then holds them where they are)."""
        if self.connected:
            raise HardwareError(f"{self.label} is already connected")
        self._connect()

    def close(self) -> None:
        """Apply the torque policy and release the backend; safe to call twice."""
        if self.connected:
            self._close()

    def enable(self, joints: Sequence[str] | str | None = None) -> None:
        """Torque on, holding the present position; all joints, or the named ones."""
        indices = self.joint_indices(joints)
        self.require_connected()
        self._enable(indices)

    def disable(self, joints: Sequence[str] | str | None = None) -> None:
        """Torque off: the joints go limp; all joints, or the named ones."""
        indices = self.joint_indices(joints)
        self.require_connected()
        self._disable(indices)

    def read(self) -> JointState:
        """Position [rad], velocity [rad/s] and effort [N m] of every joint, at `time` [s]."""
        self.require_connected()
        return self._read()

    def command(self, positions: np.ndarray) -> None:
        """Goal positions (n,) [rad]; refused (nothing moves) unless finite and within the limits."""
        angles = self.checked_positions(positions, "command")
        self.require_connected()
        self._command(angles)

    def wait_until(self, t: float) -> None:
        """Return when the backend clock reaches `t` [s] (at once if it has)."""
        try:
            finite = math.isfinite(t)
        except TypeError:
            finite = False
        if not finite:
            raise InputError(f"wait_until: expected a finite time [s], got {t!r}")
        self.require_connected()
        self._wait_until(float(t))

    def __enter__(self):
        if not self.connected:
            self.connect()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- shared checks ---------------------------------------------------------------------

    def require_connected(self) -> None:
        """HardwareError unless connected."""
        if not self.connected:
            raise HardwareError(f"{self.label} is not connected: call connect() first, or use the backend "
                                "in a with statement")

    def joint_indices(self, joints: Sequence[str] | str | None) -> list[int]:
        """Chain indices of `joints`: None -> all, a name -> that joint, names -> those;
        InputError naming the unknown ones and the arm's joints."""
        if joints is None:
            return list(range(len(self.joint_names)))
        names = [joints] if isinstance(joints, str) else list(joints)
        unknown = [name for name in names if name not in self.joint_names]
        if unknown:
            raise InputError(f"unknown joint(s) {', '.join(map(str, unknown))}; the arm {self.arm.name} has: "
                             f"{', '.join(self.joint_names)}")
        return [self.joint_names.index(name) for name in names]

    def checked_positions(self, positions, what: str) -> np.ndarray:
        """positions as a float array (n,): ShapeError unless (n,), JointLimitError for a value
        that is not finite or lies outside its joint's limits (by more than LIMIT_SLACK)."""
        angles = np.asarray(positions, dtype=float)
        n = len(self.joint_names)
        if angles.shape != (n,):
            raise ShapeError(f"{what}: expected shape ({n},) for the joints {', '.join(self.joint_names)}, "
                             f"got {angles.shape}")
        values = angles.tolist()
        if not all(low <= value <= high for value, (low, high) in zip(values, self._bounds)):  # False for NaN
            i = next(i for i, (value, (low, high)) in enumerate(zip(values, self._bounds)) if not low <= value <= high)
            limit = (float(self.lower[i]), float(self.upper[i]))
            raise JointLimitError(f"{what}: joint {self.joint_names[i]} at {float(angles[i])!r} rad is outside its "
                                  f"limits [{limit[0]:g}, {limit[1]:g}] rad; nothing was moved",
                                  joint=self.joint_names[i], angle=float(angles[i]), limit=limit)
        return angles
