"""Servo units: joint angles [rad] <-> position ticks, and the size of one LSB of the other registers.

Convention (docs/arm-files.md, `offset` and `direction`): joint angle 0 sits at the servo's centre tick (resolution / 2,
2048 of 4096) plus the joint's `offset`; `direction` -1 mirrors the joint's sense. The
offset is measured in the servo's own sense:

    servo angle from centre = offset + direction * joint angle
    ticks = resolution / 2 + servo angle * resolution / (2 pi)

Velocities follow the same sense without the offset (`direction * joint velocity`).
The LSB sizes are the X-series control tables' "Unit" column (ROBOTIS e-manual), in SI.
Shared by the model table, the Dynamixel driver and the virtual servo bus so all convert
identically.
"""

from __future__ import annotations

import math

import numpy as np

TICKS_PER_TURN = 4096  # Present/Goal_Position resolution of every X-series model
RPM = 2.0 * math.pi / 60.0  # [rad/s] per rev/min
VELOCITY_UNIT = 0.229 * RPM  # [rad/s] per LSB of Goal/Present_Velocity, Profile_Velocity (0.229 rev/min)
PROFILE_ACCELERATION_UNIT = 214.577 * RPM / 60.0  # [rad/s^2] per LSB of Profile_Acceleration (214.577 rev/min^2)
LOAD_UNIT = 0.001  # [fraction of the maximum torque] per LSB of Present_Load (0.1 %)
VOLTAGE_UNIT = 0.1  # [V] per LSB of Present_Input_Voltage and the voltage limits
RETURN_DELAY_UNIT = 2e-6  # [s] per LSB of Return_Delay_Time (2 us)
REALTIME_TICK_UNIT = 1e-3  # [s] per LSB of Realtime_Tick (1 ms)


def _check_direction(direction) -> np.ndarray:
    d = np.asarray(direction)
    if not np.all((d == 1) | (d == -1)):
        raise ValueError(f"direction must be +1 or -1, got {direction!r}")
    return d


def _plain(value, offset, direction) -> bool:
    """Python numbers and a direction of +1 or -1: numpy's per-call cost (~20x the sums) can be skipped."""
    return (type(value) in (int, float) and type(offset) in (int, float)
            and type(direction) is int and direction in (1, -1))


def radians_to_ticks(angle, *, offset=0.0, direction=1, resolution: int = TICKS_PER_TURN):
    """Joint angle(s) [rad] -> servo position ticks (rounded to the nearest integer).

    angle, offset, direction broadcast together; returns an int for scalars, else an int64 array.
    """
    if _plain(angle, offset, direction):  # one joint (the virtual bus, every poll): the same sums without numpy
        return round(resolution / 2 + (offset + direction * angle) * (resolution / (2 * math.pi)))
    d = _check_direction(direction)
    servo = np.asarray(offset, dtype=float) + d * np.asarray(angle, dtype=float)
    ticks = np.rint(resolution / 2 + servo * (resolution / (2 * math.pi))).astype(np.int64)
    return int(ticks) if ticks.ndim == 0 else ticks


def ticks_to_radians(ticks, *, offset=0.0, direction=1, resolution: int = TICKS_PER_TURN):
    """Servo position ticks -> joint angle(s) [rad]; the inverse of `radians_to_ticks`.

    Returns a float for scalars, else a float array.
    """
    if _plain(ticks, offset, direction):
        return float(direction * ((ticks - resolution / 2) * (2 * math.pi / resolution) - offset))
    d = _check_direction(direction)
    servo = (np.asarray(ticks, dtype=float) - resolution / 2) * (2 * math.pi / resolution)
    angle = d * (servo - np.asarray(offset, dtype=float))
    return float(angle) if angle.ndim == 0 else angle
