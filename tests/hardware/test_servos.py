"""ArmServos (the arm's servos as they are: read, torque, reboot) through the real dynamixel-sdk
against the virtual bus. Expected values come from the emulated servos' own registers and the
e-manual's units (2.69 mA, 0.1 %, 0.1 V, 0.229 rpm per LSB), not from the code under test."""

from __future__ import annotations

import dataclasses
import math

import pytest

from armctl.config.arm import ArmSpec, JointSpec, ServoSpec
from armctl.dynamixel.registers import HardwareErrorBit
from armctl.dynamixel.units import radians_to_ticks, ticks_to_radians
from armctl.emulator import VirtualBus
from armctl.errors import HardwareError, InputError
from armctl.hardware.dynamixel.servos import ArmServos
from armctl.hardware.profile import ProfileBackend

pytestmark = pytest.mark.usefixtures("patient_sdk")

MILLIAMPS_XM430 = 2.69e-3  # [A] per LSB of Present_Current (e-manual, XM430-W350)
LOAD_LSB = 0.001  # 0.1 % of the maximum torque per LSB of Present_Load (XL430-W250)
START = (0.5, -0.25)  # [rad]


def two_joint_arm() -> ArmSpec:
    """An XM430 (mirrored, offset) that senses current and an XL430 that reports load."""
    first = JointSpec(name="j", group="shoulder", axis=[0, 0, 1], origin=[0, 0, 0], limits=(-1.0, 1.0),
                      max_velocity=3.0, servo=ServoSpec(id=1, model="XM430-W350", offset=0.1, direction=-1))
    second = JointSpec(name="k", group="shoulder", axis=[0, 1, 0], origin=[0, 0, 0.05], limits=(-1.0, 1.0),
                       max_velocity=3.0, servo=ServoSpec(id=2, model="XL430-W250"))
    return ArmSpec(name="two", joints=(first, second), tool=[0.1, 0, 0])


@pytest.fixture(scope="module")
def bus():
    arm = two_joint_arm()
    with VirtualBus(arm, backend=ProfileBackend(arm, initial=START, load=[0.2, -0.3])) as virtual:
        yield virtual


def test_one_sync_read_gives_each_model_in_its_own_units(bus):
    arm = two_joint_arm()
    with ArmServos(arm, bus.port) as servos:
        servos.torque(servos.servos, True)  # holding: the loads show as current and load
        try:
            check_readings(arm, bus, servos)
        finally:
            servos.torque(servos.servos, False)


def check_readings(arm, bus, servos) -> None:
    """Each reading against its servo's registers in e-manual units."""
    bus.reset_stats()
    readings = servos.read()
    counted = bus.stats()
    j, k = readings["j"], readings["k"]
    one, two = bus.servo(1), bus.servo(2)
    for joint, reading, servo in ((arm.joints[0], j, one), (arm.joints[1], k, two)):
        ticks = servo.get("Present_Position")
        assert reading.position == ticks_to_radians(ticks, offset=joint.servo.offset,
                                                    direction=joint.servo.direction)
        assert abs(reading.position - START[arm.joints.index(joint)]) <= math.pi / 4096  # half a tick
        assert reading.voltage == pytest.approx(servo.get("Present_Input_Voltage") * 0.1)
        assert reading.temperature == servo.get("Present_Temperature")
        assert reading.errors == ()
    assert j.current == pytest.approx(-one.get("Present_Current") * MILLIAMPS_XM430)  # mirrored
    assert j.load is None and j.current != 0
    assert k.current is None and k.load == pytest.approx(two.get("Present_Load") * LOAD_LSB)
    assert k.load != 0
    assert j.velocity == pytest.approx(-one.get("Present_Velocity") * 0.229 * 2 * math.pi / 60)
    assert (j.voltage, k.voltage) == pytest.approx((12.0, 11.1))  # the models' nominal voltages (emulator)
    # one sync read of the block, no Hardware_Error_Status while no status packet alerts
    assert counted.get("FAST_SYNC_READ") == 1 and "READ" not in counted, counted


def test_a_hardware_error_is_read_only_when_alerted_and_a_reboot_clears_it(bus):
    arm = two_joint_arm()
    with ArmServos(arm, bus.port) as servos:
        bus.raise_error(2, HardwareErrorBit.OVERLOAD)
        bus.reset_stats()
        readings = servos.read()
        assert readings["k"].errors == ("overload",) and readings["j"].errors == ()
        assert bus.stats().get("READ") == 1  # Hardware_Error_Status of the alerting servo alone
        second = servos.select(["k"])
        assert servos.hardware_errors(second) == {"k": ("overload",)}
        servos.reboot(second[0])
        assert servos.hardware_errors(servos.servos) == {"j": (), "k": ()}
        assert servos.read()["k"].errors == ()


def test_torque_of_a_subset_is_read_back_and_holds_where_the_servo_is(bus):
    arm = two_joint_arm()
    with ArmServos(arm, bus.port) as servos:
        before = bus.servo(2).get("Present_Position")
        servos.torque(servos.select(["k"]), True)
        assert servos.torque_enabled() == {"j": False, "k": True}
        assert bus.servo(2).get("Goal_Position") == before  # held where it was, no jump
        servos.torque(servos.select(["k"]), False)
        assert servos.torque_enabled() == {"j": False, "k": False}
        with pytest.raises(InputError, match="unknown joint.*nope.*the arm two has: j, k"):
            servos.select(["nope"])


def test_a_servo_of_another_model_is_refused_at_open(bus):
    arm = two_joint_arm()
    wrong = dataclasses.replace(arm.joints[0], servo=dataclasses.replace(arm.joints[0].servo, model="XM430-W210"))
    with pytest.raises(HardwareError, match="arm file says XM430-W210, bus reports XM430-W350"):
        with ArmServos(dataclasses.replace(arm, joints=(wrong, arm.joints[1])), bus.port):
            pass


def test_ticks_round_trip_is_the_reference_of_the_reading():
    # the reference above: a joint angle through ticks and back lands within half a tick
    for angle in START:
        ticks = radians_to_ticks(angle, offset=0.1, direction=-1)
        assert abs(ticks_to_radians(ticks, offset=0.1, direction=-1) - angle) <= math.pi / 4096
