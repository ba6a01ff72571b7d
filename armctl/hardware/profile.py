"""An ideal servo model: each enabled joint follows a trapezoidal velocity profile to its goal.

No physics: a joint accelerates at its `max_acceleration` up to the lower of the joint's
`max_velocity` and its servo model's no-load speed, cruises, and decelerates to stop at the
goal, the time-optimal profile under those two limits, planned in closed form from the
joint's present position and velocity whenever the goal changes. Disabled joints stay where
they are. Time is the model's own clock, advanced by `wait_until` (no sleeping), like a
simulation in lockstep; the virtual servo bus advances it to the wall clock.

The virtual bus is a servo's firmware: it gives each joint its own profile's setpoint with
`drive` instead, and an ideal servo follows that setpoint exactly, but no faster than its
model's no-load speed and not past its hard stop (the joint's limits), where it pushes with its
stall torque. Effort is the motor's torque: the constant `load` it holds, the stall torque
against a hard stop, 0 with torque off.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from armctl.config.arm import ArmSpec
from armctl.dynamixel.table import MODELS_BY_NAME
from armctl.errors import ShapeError
from armctl.hardware.backend import BackendBase, JointState

class Trapezoid(NamedTuple):
    """One joint's planned motion from (start, p0, v0) to rest at the goal, along `sign`."""

    start: float  # [s] plan time
    p0: float  # [rad]
    v0: float  # [rad/s] initial velocity along `sign` (negative: moving away at first)
    sign: float  # +1 or -1: direction of the goal seen from where the joint can stop
    peak: float  # [rad/s] cruise speed along `sign`
    accel: float  # [rad/s^2]
    t1: float  # [s] end of the first ramp (from v0 to peak)
    t2: float  # [s] end of the cruise
    goal: float  # [rad] where it comes to rest

    @classmethod
    def plan(cls, start: float, p0: float, v0: float, goal: float, vmax: float, amax: float) -> Trapezoid:
        stop = p0 + v0 * abs(v0) / (2 * amax)  # where a full brake would end
        sign = 1.0 if goal >= stop else -1.0
        distance, v0s = sign * (goal - p0), sign * v0
        peak = min(vmax, math.sqrt(max(amax * distance + v0s * v0s / 2, 0.0)))
        ramp = abs(peak - v0s) / amax
        ramp_distance = (peak + v0s) / 2 * ramp
        cruise = max(distance - ramp_distance - peak * peak / (2 * amax), 0.0) / peak if peak > 0 else 0.0
        return cls(start, p0, v0s, sign, peak, amax, ramp, ramp + cruise, goal)

    def state(self, t: float) -> tuple[float, float]:
        """(position [rad], velocity [rad/s]) at time `t` [s]."""
        tau = max(t - self.start, 0.0)
        if tau >= self.t2 + self.peak / self.accel:
            return self.goal, 0.0  # at rest, exactly at the goal
        a1 = self.accel if self.peak >= self.v0 else -self.accel
        if tau <= self.t1:
            d, v = self.v0 * tau + a1 * tau * tau / 2, self.v0 + a1 * tau
        else:
            d1 = (self.v0 + self.peak) / 2 * self.t1
            if tau <= self.t2:
                d, v = d1 + self.peak * (tau - self.t1), self.peak
            else:
                brake = min(tau - self.t2, self.peak / self.accel)
                d = d1 + self.peak * (self.t2 - self.t1) + self.peak * brake - self.accel * brake * brake / 2
                v = self.peak - self.accel * brake
        return self.p0 + self.sign * d, self.sign * v


class ProfileBackend(BackendBase):
    """`Backend` whose joints move along ideal trapezoidal profiles.

    arm: the arm; initial: (n,) start angles [rad] (default zeros, clipped to the limits);
    load: (n,) constant external torque [N m] each enabled joint holds (reported as effort).
    """

    def __init__(self, arm: ArmSpec, *, initial=None, load=None):
        super().__init__(arm)
        n = len(arm.joints)
        start = np.zeros(n) if initial is None else np.asarray(initial, dtype=float)
        if start.shape != (n,):
            raise ShapeError(f"initial: expected {n} joint angles, got shape {start.shape}")
        self._load = np.zeros(n) if load is None else np.asarray(load, dtype=float)
        if self._load.shape != (n,):
            raise ShapeError(f"load: expected {n} torques, got shape {self._load.shape}")
        models = [MODELS_BY_NAME[j.servo.model] for j in arm.joints]
        self._servo_speed = np.array([m.max_velocity for m in models])
        self._stall = np.array([m.stall_torque for m in models])
        self._vmax = np.minimum([j.max_velocity for j in arm.joints], self._servo_speed)
        self._amax = np.array([j.max_acceleration for j in arm.joints], dtype=float)
        self._time = 0.0
        self._goal = np.clip(start, self.lower, self.upper)
        self._connected = False
        self._plans = [self._rest(p) for p in self._goal]
        self._enabled = np.zeros(n, dtype=bool)
        self._setpoint = np.full(n, np.nan)  # [rad] drive()'s setpoints; NaN: the trapezoids rule
        self._driven_velocity = np.zeros(n)  # [rad/s] of the driven joints over the last step

    def _rest(self, position: float) -> Trapezoid:
        return Trapezoid(self._time, float(position), 0.0, 1.0, 0.0, 1.0, 0.0, 0.0, float(position))

    def _driven(self) -> np.ndarray:
        return self._enabled & ~np.isnan(self._setpoint)

    def _states(self) -> tuple[np.ndarray, np.ndarray]:
        states = [plan.state(self._time) for plan in self._plans]
        velocity = np.array([v for _, v in states])
        return np.array([p for p, _ in states]), np.where(self._driven(), self._driven_velocity, velocity)

    def _replan(self, mask: np.ndarray) -> None:
        position, velocity = self._states()
        for i in np.flatnonzero(mask):
            if self._enabled[i]:
                self._plans[i] = Trapezoid.plan(self._time, position[i], velocity[i], self._goal[i],
                                                self._vmax[i], self._amax[i])
            else:
                self._plans[i] = self._rest(position[i])

    # --- lifecycle --------------------------------------------------------------------
    @property
    def connected(self) -> bool:
        return self._connected

    @property
    def label(self) -> str:
        return f"the ideal servos of {self.arm.name}"

    def _connect(self) -> None:
        """Nothing to open: the model is ready when built."""
        self._connected = True

    def _close(self) -> None:
        """Torque off: every joint stops where it is."""
        self._disable(list(range(len(self.joint_names))))
        self._connected = False

    def _mask(self, indices: list[int]) -> np.ndarray:
        mask = np.zeros(len(self.joint_names), dtype=bool)
        mask[indices] = True
        return mask

    def _enable(self, indices: list[int]) -> None:
        """Torque on, holding the present position."""
        mask = self._mask(indices) & ~self._enabled
        self._goal[mask] = self._states()[0][mask]
        self._enabled |= mask
        self._replan(mask)

    def _disable(self, indices: list[int]) -> None:
        """Torque off: an ideal joint without torque stops dead where it is."""
        mask = self._mask(indices)
        self._enabled &= ~mask
        self._setpoint[mask] = np.nan
        self._replan(mask)

    # --- cycle ------------------------------------------------------------------------
    def _command(self, positions: np.ndarray) -> None:
        """Goal positions (n,) [rad]; the enabled joints replan."""
        goal = np.clip(positions, self.lower, self.upper)  # within LIMIT_SLACK of them already
        changed = (goal != self._goal) | self._driven()
        self._setpoint[:] = np.nan
        self._goal = goal
        self._replan(changed & self._enabled)

    def drive(self, setpoints) -> None:
        """The servos' own position setpoints (n,) [rad], not bounded by the joint limits (see module doc).

        The emulated servo firmware's path; the control loop's is `command`, which keeps to the limits.
        """
        self.require_connected()
        setpoints = np.asarray(setpoints, dtype=float)
        if setpoints.shape != self._setpoint.shape:
            raise ShapeError(f"drive: expected {self._setpoint.size} setpoints, got shape {setpoints.shape}")
        self._setpoint = np.where(self._enabled, setpoints, np.nan)

    def _pushing(self, position: np.ndarray) -> np.ndarray:
        """(n,) -1, 0 or +1: a driven joint held at a hard stop by a setpoint beyond it, and which way."""
        beyond = np.where(self._setpoint > self.upper, 1.0, np.where(self._setpoint < self.lower, -1.0, 0.0))
        at_stop = np.where(beyond > 0, position >= self.upper, position <= self.lower)  # clipped there
        return np.where(self._driven() & at_stop, beyond, 0.0)

    def _read(self) -> JointState:
        position, velocity = self._states()
        pushing = self._pushing(position)
        effort = np.where(pushing != 0, pushing * self._stall, np.where(self._enabled, self._load, 0.0))
        return JointState(self._time, position, velocity, effort)

    def now(self) -> float:
        return self._time

    def _wait_until(self, t: float) -> None:
        """Advance the model clock to `t` [s] (no-op if `t` is not ahead); driven joints step to their setpoints."""
        dt = t - self._time
        if dt <= 0:
            return
        driven = self._driven()
        position, _ = self._states()
        reach = self._servo_speed * dt
        moved = np.clip(position + np.clip(self._setpoint - position, -reach, reach), self.lower, self.upper)
        self._time = t
        for i in np.flatnonzero(driven):
            self._plans[i] = self._rest(moved[i])
        stopped = (moved <= self.lower) | (moved >= self.upper)  # at a hard stop: no speed left
        self._driven_velocity = np.where(driven & ~stopped, (moved - position) / dt, 0.0)
