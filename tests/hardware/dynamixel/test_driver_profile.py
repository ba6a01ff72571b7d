"""The driver's profile settings, obeyed by the emulated arm.

`DynamixelBackend` writes Profile Velocity from each joint's max_velocity and no servo-side
acceleration ramp (a velocity-based profile re-plans to rest at every goal, so a plan streamed
through a ramp would trail it). The emulated servos then plan what the e-manual says for those
registers, and the motion the driver reads back keeps to max_velocity even for a goal sent as a jump.
"""

import math

import numpy as np
import pytest

from conftest import mixed_arm

from armctl.dynamixel.units import VELOCITY_UNIT
from armctl.emulator import VirtualBus
from armctl.emulator.profile import TICKS_PER_RAD, ProfileKind
from armctl.hardware.dynamixel.backend import DynamixelBackend

pytestmark = pytest.mark.usefixtures("patient_sdk")  # see conftest: a loaded machine is slow


def test_a_jump_moves_at_the_arm_files_max_velocity():
    arm = mixed_arm()  # j0: XM430-W350, max_velocity 3.0 rad/s (the servo's own top: 4.8)
    target = np.array([1.5, 0.0, 0.0])  # [rad]
    with VirtualBus(arm) as bus, DynamixelBackend(arm, bus.port) as backend:
        backend.enable()
        backend.command(target)
        backend.read()  # the bus takes a goal in after its reply; a read is answered after it has
        planned = bus.servo(1).profile
        cap = math.ceil(arm.joints[0].max_velocity / VELOCITY_UNIT) * VELOCITY_UNIT  # [rad/s] Profile Velocity
        assert planned.kind == ProfileKind.RECTANGULAR
        assert planned.end - planned.pieces[0].start == pytest.approx(1.5 / cap, abs=1 / (cap * TICKS_PER_RAD))
        speeds = []
        deadline = backend.now() + 5.0
        while abs(backend.read().position[0] - 1.5) > 1 / TICKS_PER_RAD and backend.now() < deadline:
            speeds.append(backend.read().velocity[0])
        assert backend.read().position == pytest.approx(target, abs=1 / TICKS_PER_RAD)
        assert max(speeds) <= cap + VELOCITY_UNIT and max(speeds) >= cap - VELOCITY_UNIT
