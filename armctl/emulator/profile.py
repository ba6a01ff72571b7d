"""The X-series profile generator: where a servo's setpoint is at each instant after a Goal Position.

Pure functions of time, no I/O. Follows the e-manual's "What is the Profile" (e.g.
https://emanual.robotis.com/docs/en/dxl/x/xm430-w350/#what-is-the-profile) and the Profile
Velocity (112), Profile Acceleration (108), Drive Mode (10) and Moving Status (123) sections:

- velocity-based (Drive Mode bit 2 clear): Profile Velocity is the top speed (0.229 rev/min a
  LSB), Profile Acceleration the acceleration (214.577 rev/min^2 a LSB). PV = 0: no profile,
  the setpoint steps to the goal; PV > 0, PA = 0: rectangular (the speed jumps to PV); both
  > 0: trapezoidal, or triangular when PV is not reached. The ramps last
  t1 = 64 * PV / PA [ms] and the whole move t1 + 64 * |distance| / PV [ms];
- time-based (bit 2 set): Profile Velocity is the move's total time and Profile Acceleration
  its acceleration time [ms], at most half the total; PV = 0 steps;
- a new goal during a move is planned from where the setpoint is and how fast it moves, so a
  goal streamed every control cycle gives one smooth motion.

Positions are ticks, velocities ticks/s, times seconds (the bus clock). A `Profile` is a list of
constant-acceleration pieces; its `kind` is Moving Status bits 4-5.
"""

from __future__ import annotations

import math
from enum import IntEnum
from typing import NamedTuple

from armctl.dynamixel.units import PROFILE_ACCELERATION_UNIT, TICKS_PER_TURN, VELOCITY_UNIT
from armctl.hardware.profile import Trapezoid

TIME_BASED = 0b100  # Drive Mode bit 2: time-based profile
PROFILE_TIME_UNIT = 1e-3  # [s] per LSB of Profile Velocity / Acceleration in a time-based profile
TICKS_PER_RAD = TICKS_PER_TURN / (2 * math.pi)


class ProfileKind(IntEnum):
    """Moving Status (123) bits 4-5: the velocity profile the last Goal Position started."""

    STEP = 0b00  # profile not used
    RECTANGULAR = 0b01
    TRIANGULAR = 0b10
    TRAPEZOIDAL = 0b11


class Piece(NamedTuple):
    """Constant acceleration from `start` on."""

    start: float  # [s]
    position: float  # [ticks] at start
    velocity: float  # [ticks/s] at start
    acceleration: float  # [ticks/s^2]


class Profile(NamedTuple):
    """A planned motion: pieces in time order, the last one at rest at `goal` from `end` on."""

    pieces: tuple[Piece, ...]
    kind: ProfileKind

    @property
    def goal(self) -> float:
        """[ticks] where the motion ends."""
        return self.pieces[-1].position

    @property
    def end(self) -> float:
        """[s] when the setpoint arrives at the goal."""
        return self.pieces[-1].start

    def ongoing(self, t: float) -> bool:
        """Moving Status bit 1: the setpoint has not arrived by time `t` [s]."""
        return t < self.end

    def state(self, t: float) -> tuple[float, float]:
        """(setpoint [ticks], its velocity [ticks/s]) at time `t` [s]: Position/Velocity Trajectory."""
        piece = self.pieces[0]
        for later in self.pieces[1:]:
            if later.start > t:
                break
            piece = later
        tau = max(t - piece.start, 0.0)
        return (piece.position + piece.velocity * tau + piece.acceleration * tau * tau / 2,
                piece.velocity + piece.acceleration * tau)


def at_rest(t: float, position: float) -> Profile:
    """The setpoint held at `position` [ticks] from `t` [s] on (torque on, a stop)."""
    return Profile((Piece(t, position, 0.0, 0.0),), ProfileKind.STEP)


def _pieces(t: float, position: float, velocity: float, segments) -> tuple[Piece, ...]:
    """Pieces from (t, position, velocity) through `segments` of (duration [s], acceleration)."""
    pieces = []
    for duration, acceleration in segments:
        pieces.append(Piece(t, position, velocity, acceleration))
        position += velocity * duration + acceleration * duration * duration / 2
        velocity += acceleration * duration
        t += duration
    return tuple(pieces)


def velocity_based(t: float, position: float, velocity: float, goal: float,
                   profile_velocity: int, profile_acceleration: int) -> Profile:
    """The velocity-based profile from (position [ticks], velocity [ticks/s]) at `t` [s] to rest at `goal`.

    profile_velocity, profile_acceleration: the registers' raw values (0 = no limit).
    """
    if profile_velocity == 0:
        return Profile((Piece(t, goal, 0.0, 0.0),), ProfileKind.STEP)
    vmax = profile_velocity * VELOCITY_UNIT * TICKS_PER_RAD
    if profile_acceleration == 0:
        distance = goal - position
        speed = math.copysign(vmax, distance)
        return Profile((Piece(t, position, speed, 0.0),
                        Piece(t + abs(distance) / vmax, goal, 0.0, 0.0)), ProfileKind.RECTANGULAR)
    amax = profile_acceleration * PROFILE_ACCELERATION_UNIT * TICKS_PER_RAD
    plan = Trapezoid.plan(t, position, velocity, goal, vmax, amax)
    ramp = plan.accel if plan.peak >= plan.v0 else -plan.accel
    brake = plan.peak / plan.accel
    pieces = _pieces(t, position, velocity, ((plan.t1, plan.sign * ramp), (plan.t2 - plan.t1, 0.0),
                                             (brake, -plan.sign * plan.accel)))
    kind = ProfileKind.TRAPEZOIDAL if plan.peak >= vmax * (1 - 1e-9) else ProfileKind.TRIANGULAR
    return Profile((*pieces, Piece(t + plan.t2 + brake, goal, 0.0, 0.0)), kind)


def time_based(t: float, position: float, velocity: float, goal: float,
               total_ms: int, acceleration_ms: int) -> Profile:
    """The time-based profile: from (position, velocity) at `t` to rest at `goal` `total_ms` later.

    The speed ramps from `velocity` to a cruise speed over the acceleration time, cruises, and
    ramps to 0 over the acceleration time again (at most half the total, as the e-manual bounds it).
    """
    if total_ms == 0:
        return Profile((Piece(t, goal, 0.0, 0.0),), ProfileKind.STEP)
    total = total_ms * PROFILE_TIME_UNIT
    ramp = min(acceleration_ms * PROFILE_TIME_UNIT, total / 2)
    if ramp == 0:
        return Profile((Piece(t, position, (goal - position) / total, 0.0), Piece(t + total, goal, 0.0, 0.0)),
                       ProfileKind.RECTANGULAR)
    # distance = velocity * ramp / 2 + cruise * (total - ramp)
    cruise = (goal - position - velocity * ramp / 2) / (total - ramp)
    pieces = _pieces(t, position, velocity, ((ramp, (cruise - velocity) / ramp), (total - 2 * ramp, 0.0),
                                             (ramp, -cruise / ramp)))
    kind = ProfileKind.TRIANGULAR if ramp == total / 2 else ProfileKind.TRAPEZOIDAL
    return Profile((*pieces, Piece(t + total, goal, 0.0, 0.0)), kind)


def plan(t: float, position: float, velocity: float, goal: float, *, drive_mode: int,
         profile_velocity: int, profile_acceleration: int) -> Profile:
    """The profile a Goal Position `goal` [ticks] written at `t` [s] starts, from the registers' values."""
    if drive_mode & TIME_BASED:
        return time_based(t, position, velocity, goal, profile_velocity, profile_acceleration)
    return velocity_based(t, position, velocity, goal, profile_velocity, profile_acceleration)
