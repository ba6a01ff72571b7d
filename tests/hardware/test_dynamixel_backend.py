"""DynamixelBackend through the real dynamixel-sdk against the project's virtual servo bus.

The virtual bus (`armctl.emulator.bus.VirtualBus`) serves the arm's servos on
a pseudo-terminal with the ideal `ProfileBackend` behind them; its instruction counters say
what went over the wire. Expected numbers are computed here from the e-manual's units, not
taken from the driver.
"""

from __future__ import annotations

import dataclasses
import errno
import logging
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import serial
from dynamixel_sdk import PortHandler, Protocol2PacketHandler
from dynamixel_sdk.robotis_def import COMM_PORT_BUSY, COMM_RX_TIMEOUT

from armctl.cli import main
from armctl.config.arm import ArmSpec, JointSpec, ServoSpec
from armctl.config import find_arm, load_arm
from armctl.errors import HardwareError, InputError, JointLimitError, ServoError, ShapeError
from armctl.hardware.dynamixel import bus as dynamixel_bus
from armctl.hardware.backend import Backend
from armctl.hardware.dynamixel.backend import DynamixelBackend
from armctl.hardware.dynamixel.messages import (
    describe_hardware_error,
    describe_open_error,
    describe_packet_error,
    describe_result,
)
from armctl.dynamixel.table import MODELS_BY_NAME
from armctl.dynamixel.units import PROFILE_ACCELERATION_UNIT, RPM
from armctl.hardware.profile import ProfileBackend
from armctl.emulator import Faults, ServoRemoval, VirtualBus

pytestmark = pytest.mark.usefixtures("patient_sdk")  # see conftest: a loaded machine is slow

ARM4 = load_arm(find_arm("armctl-4"))
REPO = Path(__file__).resolve().parents[2]


def one_joint_arm(model: str, *, offset=0.0, direction=1, servo_id=1, max_velocity=3.0) -> ArmSpec:
    joint = JointSpec(name="j", group="shoulder", axis=[0, 0, 1], origin=[0, 0, 0], limits=(-1.0, 1.0),
                      max_velocity=max_velocity,
                      servo=ServoSpec(id=servo_id, model=model, offset=offset, direction=direction))
    return ArmSpec(name=f"one-{model}", joints=(joint,), tool=[0.1, 0, 0])


def with_model(arm: ArmSpec, index: int, model: str) -> ArmSpec:
    joints = list(arm.joints)
    joints[index] = dataclasses.replace(joints[index], servo=dataclasses.replace(joints[index].servo, model=model))
    return dataclasses.replace(arm, joints=tuple(joints))


def settle(backend: DynamixelBackend, goal, seconds: float):
    """Command `goal` every 5 ms for `seconds` of wall time; the last JointState."""
    end = backend.now() + seconds
    while True:
        backend.command(goal)
        state = backend.read()
        if state.time >= end:
            return state
        backend.wait_until(state.time + 0.005)


def sdk_torque_on(port_name: str, ids) -> None:
    """Turn torque on from another client (the plain SDK), as a previous program may have left it."""
    port, ph = PortHandler(port_name), Protocol2PacketHandler()
    assert port.openPort()
    for servo_id in ids:
        result, error = ph.write1ByteTxRx(port, servo_id, 64, 1)
        assert (result, error) == (0, 0)
    port.closePort()


@pytest.fixture
def vbus():
    with VirtualBus(ARM4) as bus:
        yield bus


def test_is_a_backend_and_connect_configures_every_servo(vbus):
    sdk_torque_on(vbus.port, [1, 2])  # EEPROM is locked while torque is on: connect must cope
    backend = DynamixelBackend(ARM4, vbus.port, return_delay_us=20)
    assert isinstance(backend, Backend)
    with backend:
        assert [(s.id, s.model.name, s.firmware) for s in backend.servos] == \
            [(i, "XM430-W350", 45) for i in (1, 2, 3, 4)]
        assert backend.fast_sync_read is True
        assert backend.latency_timer_ms is None  # a pty has no USB latency timer
        for joint in ARM4.joints:
            servo = vbus.servo(joint.servo.id)
            assert servo.get("Torque_Enable") == 0
            assert servo.get("Operating_Mode") == 3
            assert servo.get("Return_Delay_Time") == 10  # 2 us units
            unit = 0.229 * 2 * math.pi / 60  # [rad/s] per LSB, e-manual
            assert servo.get("Profile_Velocity") == math.ceil(joint.max_velocity / unit)
            assert servo.get("Profile_Acceleration") == 0  # a streamed plan must not trail a servo-side ramp
    assert PROFILE_ACCELERATION_UNIT == pytest.approx(214.577 * RPM / 60)


def test_wrong_model_is_refused_and_torque_goes_off_on_the_way_out():
    emulated = with_model(ARM4, 1, "XL430-W250")
    with VirtualBus(emulated) as bus:
        sdk_torque_on(bus.port, [1, 2])
        with pytest.raises(HardwareError, match=re.escape(
                "servo 2: arm file says XM430-W350, bus reports XL430-W250 (model 1060)")):
            DynamixelBackend(ARM4, bus.port).connect()
        assert [bus.servo(i).get("Torque_Enable") for i in (1, 2)] == [0, 0]
        with DynamixelBackend(emulated, bus.port) as backend:  # the port was released
            assert backend.servos[1].model.name == "XL430-W250"


def test_a_second_process_on_the_port_gets_a_clear_error(vbus):
    with DynamixelBackend(ARM4, vbus.port):
        with pytest.raises(HardwareError, match="the port is in use by another program"):
            DynamixelBackend(ARM4, vbus.port).connect()


def test_using_the_backend_before_connect_or_after_close_says_so(vbus):
    backend = DynamixelBackend(ARM4, vbus.port)
    with pytest.raises(HardwareError, match=r"not connected: call connect\(\)"):
        backend.read()
    with backend:
        backend.read()
    with pytest.raises(HardwareError, match=r"not connected: call connect\(\)"):
        backend.command(np.zeros(4))


def test_a_missing_port_says_what_to_check():
    with pytest.raises(HardwareError, match=r"cannot open /dev/nonexistent-dxl: no such device"):
        DynamixelBackend(ARM4, "/dev/nonexistent-dxl").connect()


def test_each_cycle_is_one_sync_write_and_one_fast_sync_read_and_the_arm_moves(vbus):
    goal = np.array([0.3, -0.2, 0.1, 0.4])
    with DynamixelBackend(ARM4, vbus.port) as backend:
        backend.enable()
        backend.read()  # the first read polls status
        vbus.reset_stats()
        retried = backend.stats.retries  # a loaded machine may delay the bus past a timeout
        cycles = 40
        for _ in range(cycles):
            backend.command(goal)
            state = backend.read()
        retried = backend.stats.retries - retried
        assert vbus.stats() == {"SYNC_WRITE": cycles, "FAST_SYNC_READ": cycles + retried}
        # the ideal servos take ≈ 0.36 s for joint 4's 0.4 rad (12.6 rad/s² triangle): settle for 1 s
        state = settle(backend, goal, 1.0)
        tick = 2 * math.pi / 4096
        np.testing.assert_allclose(state.position, goal, atol=tick)
        np.testing.assert_allclose(state.velocity, 0.0, atol=1e-12)


def test_plain_sync_read_when_a_firmware_lacks_fast_sync_read(vbus):
    vbus.servo(3).set("Firmware_Version", 44)  # below the X430's v45
    with DynamixelBackend(ARM4, vbus.port) as backend:
        assert backend.fast_sync_read is False
        backend.read()
        vbus.reset_stats()
        retried = backend.stats.retries
        backend.command(np.zeros(4))
        backend.read()
        assert vbus.stats() == {"SYNC_WRITE": 1, "SYNC_READ": 1 + backend.stats.retries - retried}


def test_read_is_one_transaction_and_status_is_read_on_request(vbus):
    with DynamixelBackend(ARM4, vbus.port) as backend:
        assert backend.status == {}
        vbus.reset_stats()
        retried = backend.stats.retries
        for _ in range(20):
            backend.read()
        assert vbus.stats() == {"FAST_SYNC_READ": 20 + backend.stats.retries - retried}  # no status polls
        vbus.reset_stats()
        retried = backend.stats.retries
        status = backend.poll_status()
        assert vbus.stats() == {"FAST_SYNC_READ": 2 + backend.stats.retries - retried}  # voltage+temperature, errors
        first = status["elbow_pitch"]
        assert first is backend.status["elbow_pitch"]
        assert first.hardware_error == ()
        assert first.voltage == pytest.approx(vbus.servo(4).get("Present_Input_Voltage") * 0.1)
        assert first.temperature == vbus.servo(4).get("Present_Temperature")


def test_position_limits_are_written_when_asked():
    arm = one_joint_arm("XM430-W350", offset=0.2, direction=-1)  # limits (-1, 1) rad
    with VirtualBus(arm) as bus:
        with DynamixelBackend(arm, bus.port, write_position_limits=True):
            ticks = [2048 + (0.2 - 1 * angle) * 4096 / (2 * math.pi) for angle in (1.0, -1.0)]  # mirrored
            assert (bus.servo(1).get("Min_Position_Limit"), bus.servo(1).get("Max_Position_Limit")) == \
                tuple(round(t) for t in ticks)
        with DynamixelBackend(arm, bus.port):  # by default the servo's limits are left alone
            assert bus.servo(1).get("Max_Position_Limit") == round(ticks[1])


def test_eeprom_write_with_torque_on_turns_torque_off_first(vbus):
    with DynamixelBackend(ARM4, vbus.port) as backend:
        backend.enable(["shoulder_roll"])
        assert vbus.servo(3).get("Torque_Enable") == 1
        register = MODELS_BY_NAME["XM430-W350"].register("Moving_Threshold")
        backend.bus.write(3, register, 20)
        assert vbus.servo(3).get("Moving_Threshold") == 20
        assert vbus.servo(3).get("Torque_Enable") == 0


def test_homing_offset_whose_bytes_hold_ff_ff_fd_round_trips(vbus):
    register = MODELS_BY_NAME["XM430-W350"].register("Homing_Offset")
    assert register.encode(-131073) == bytes([0xFF, 0xFF, 0xFD, 0xFF])
    with DynamixelBackend(ARM4, vbus.port) as backend:
        backend.bus.write(1, register, -131073)
        assert vbus.servo(1).get("Homing_Offset") == -131073
        assert backend.bus.read(1, register) == -131073


def test_fast_sync_read_of_a_block_whose_bytes_hold_ff_ff_fd():
    # Servo 1 creeps backwards at -3 LSB (-0.072 rad/s) against -1 LSB of current: its block
    # Present_Current FF FF | Present_Velocity FD FF FF FF | ... holds FF FF FD. (Stuffed or
    # not on the wire depending on the device; the emulator sends fast replies unstuffed.)
    model = MODELS_BY_NAME["XM430-W350"]
    velocity = 3 * model.velocity_unit
    one_lsb = model.current_unit * model.stall_torque / model.stall_current  # [N m] per current LSB
    arm = one_joint_arm("XM430-W350", max_velocity=velocity)
    second = dataclasses.replace(arm.joints[0], name="k", servo=ServoSpec(id=2, model="XM430-W350"))
    arm = dataclasses.replace(arm, joints=(arm.joints[0], second))
    plant = ProfileBackend(arm, initial=[0.5, -0.25], load=[-one_lsb, 0.0])
    with VirtualBus(arm, backend=plant) as bus, DynamixelBackend(arm, bus.port) as backend:
        assert backend.fast_sync_read
        backend.enable(["j"])
        backend.command(np.array([-0.9, -0.25]))
        backend.wait_until(backend.now() + 0.05)
        for _ in range(5):
            state = backend.read()
            assert bus.servo(1).get("Present_Current") == -1
            assert bus.servo(1).get("Present_Velocity") == -3
            assert state.velocity[0] == pytest.approx(-velocity, abs=1e-12)
            assert state.effort[0] == pytest.approx(-one_lsb, abs=1e-12)
            assert state.position[1] == pytest.approx(-0.25, abs=2 * math.pi / 4096)


def test_dropped_replies_are_retried_and_counted():
    with VirtualBus(ARM4, faults=Faults(drop=0.01, seed=3)) as bus:
        with DynamixelBackend(ARM4, bus.port, retries=3) as backend:
            backend.enable()
            for _ in range(200):
                backend.command(np.zeros(4))
                backend.read()
            dropped = bus.stats()["dropped"]
        assert dropped > 0
        assert backend.stats.retries > 0
        assert sum(backend.stats.failures.values()) == backend.stats.retries


def test_a_removed_servo_is_named(vbus):
    with DynamixelBackend(ARM4, vbus.port, retries=1) as backend:
        backend.read()
        vbus.remove_servo(3)
        time.sleep(0.01)
        with pytest.raises(HardwareError, match=r"servo 3 \(shoulder_roll\) does not answer \(reading present "
                                                r"state\).*There is no status packet|servo 3 \(shoulder_roll\) "
                                                r"does not answer \(reading present state\).*Incorrect status"):
            backend.read()


def test_overload_bit_raises_servo_error_naming_servo_and_bit(vbus):
    with DynamixelBackend(ARM4, vbus.port) as backend:
        backend.enable()
        backend.read()
        vbus.raise_error(2, 5)
        time.sleep(0.01)
        with pytest.raises(ServoError, match=r"servo 2 \(shoulder_pitch\): hardware error: overload") as caught:
            backend.read()
        assert caught.value.servo_id == 2
        assert caught.value.bits == ("overload",)
        backend.reboot(2)  # clears it; the servo is configured again
        assert vbus.servo(2).get("Hardware_Error_Status") == 0
        assert vbus.servo(2).get("Operating_Mode") == 3
        backend.read()


@pytest.mark.parametrize("hold", [False, True])
def test_torque_off_on_close_unless_told_to_hold(vbus, hold):
    with DynamixelBackend(ARM4, vbus.port, hold_on_close=hold) as backend:
        backend.enable()
        assert [vbus.servo(i).get("Torque_Enable") for i in (1, 2, 3, 4)] == [1] * 4
    assert [vbus.servo(i).get("Torque_Enable") for i in (1, 2, 3, 4)] == [int(hold)] * 4


def test_torque_off_on_an_exception_inside_the_with_block(vbus):
    with pytest.raises(KeyboardInterrupt):
        with DynamixelBackend(ARM4, vbus.port) as backend:
            backend.enable()
            raise KeyboardInterrupt
    assert [vbus.servo(i).get("Torque_Enable") for i in (1, 2, 3, 4)] == [0] * 4


def test_ctrl_c_while_waiting_for_a_reply_still_turns_torque_off(vbus):
    def interrupt(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGALRM, interrupt)
    try:
        with pytest.raises(KeyboardInterrupt):
            with DynamixelBackend(ARM4, vbus.port) as backend:
                backend.enable()
                vbus.remove_servo(4)  # the next read waits for its timeout ...
                time.sleep(0.01)
                signal.setitimer(signal.ITIMER_REAL, 0.005)  # ... and Ctrl-C arrives meanwhile
                backend.read()
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    assert [vbus.servo(i).get("Torque_Enable") for i in (1, 2, 3)] == [0, 0, 0]


def test_bad_commands_are_refused_and_nothing_is_sent(vbus):
    with DynamixelBackend(ARM4, vbus.port) as backend:
        vbus.reset_stats()
        with pytest.raises(ShapeError, match=r"command: expected shape \(4,\) for the joints .*got \(3,\)"):
            backend.command(np.zeros(3))
        with pytest.raises(JointLimitError, match=r"command: joint elbow_pitch at 3.0 rad is outside its limits"):
            backend.command(np.array([0, 0, 0, 3.0]))
        with pytest.raises(JointLimitError, match=r"command: joint shoulder_yaw at nan rad"):
            backend.command(np.array([math.nan, 0, 0, 0]))
        with pytest.raises(InputError, match=r"unknown joint\(s\) wrist; the arm armctl-4 has: shoulder_yaw"):
            backend.enable(["wrist"])
        assert vbus.stats() == {}


@pytest.mark.parametrize("model", sorted(MODELS_BY_NAME))
def test_offset_and_direction_round_trip_for_every_model(model):
    offset, direction, goal = 0.4, -1, 0.3
    arm = one_joint_arm(model, offset=offset, direction=direction)
    with VirtualBus(arm) as bus, DynamixelBackend(arm, bus.port) as backend:
        backend.enable()
        state = settle(backend, np.array([goal]), 0.8)  # the ideal servo needs ≈ 0.25 s: margin for load
        resolution = MODELS_BY_NAME[model].resolution
        # docs/arm-files.md: ticks = centre + (offset + direction * angle) * resolution / (2 pi)
        expected = round(resolution / 2 + (offset + direction * goal) * resolution / (2 * math.pi))
        assert bus.servo(1).get("Goal_Position") == expected
        assert bus.servo(1).get("Present_Position") == expected
        assert state.position[0] == pytest.approx(goal, abs=2 * math.pi / resolution)


def test_latency_timer_above_1ms_warns_with_the_fix(tmp_path, monkeypatch, caplog):
    device = tmp_path / "ttyUSB7"
    device.write_text("")
    (tmp_path / "sysfs" / "ttyUSB7").mkdir(parents=True)
    (tmp_path / "sysfs" / "ttyUSB7" / "latency_timer").write_text("16\n")
    monkeypatch.setattr(dynamixel_bus, "LATENCY_SYSFS", tmp_path / "sysfs")
    with caplog.at_level(logging.WARNING, logger="armctl.hardware.dynamixel.bus"):
        assert dynamixel_bus.check_latency_timer(str(device)) == 16
    assert "latency timer is 16 ms, which caps the control loop at about 62 Hz" in caplog.text
    assert "echo 1 | sudo tee " in caplog.text and "udev rule" in caplog.text


def _armctl(*args, **kwargs):
    env = dict(os.environ, PYTHONPATH=str(REPO))
    return subprocess.Popen([sys.executable, "-m", "armctl", *args], cwd=REPO, env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, **kwargs)


def test_scan_finds_the_servos_of_armctl_emulate():
    emulate = _armctl("emulate", "--arm", "armctl-4", "--ideal")
    try:
        port = emulate.stdout.readline().strip()
        assert port.startswith("/dev/"), emulate.stderr.read() if emulate.poll() is not None else port
        scan = _armctl("scan", "--port", port, "--baud", "1000000", "57600")
        out, err = scan.communicate(timeout=60)
        assert scan.returncode == 0, err
        rows = re.findall(r"^\s*(\d+)\s+(\d+)\s+(\S+)\s+(\d+)\s*$", out, re.MULTILINE)
        # each servo once, at the arm's 1 Mbit/s: at 57 600 bit/s they hear only noise
        assert sorted(rows) == [("1000000", str(i), "XM430-W350", "45") for i in (1, 2, 3, 4)]
    finally:
        emulate.terminate()
        emulate.wait(timeout=10)
    assert emulate.returncode == 0


def test_scan_of_a_port_that_cannot_be_opened_exits_2():
    scan = _armctl("scan", "--port", "/dev/nonexistent-dxl")
    out, err = scan.communicate(timeout=30)
    assert scan.returncode == 2
    assert "cannot open /dev/nonexistent-dxl: no such device" in err


@pytest.mark.parametrize("code, text, expected", [
    (errno.EACCES, "[Errno 13] could not open port /dev/ttyUSB0: [Errno 13] Permission denied",
     "cannot open /dev/ttyUSB0: permission denied; add your user to the dialout group"),
    (errno.EAGAIN, "Could not exclusively lock port /dev/ttyUSB0: [Errno 11] Resource temporarily unavailable",
     "cannot open /dev/ttyUSB0: the port is in use by another program"),
    (errno.ENOENT, "[Errno 2] could not open port /dev/ttyUSB0: [Errno 2] No such file or directory",
     "cannot open /dev/ttyUSB0: no such device; is the adapter plugged in?"),
])
def test_open_errors_say_what_to_do(code, text, expected):
    assert describe_open_error("/dev/ttyUSB0", serial.SerialException(code, text)).startswith(expected)


def test_sdk_results_keep_the_sdk_text_and_add_the_fix():
    assert describe_result(COMM_RX_TIMEOUT).startswith(
        "[TxRxResult] There is no status packet! (no reply: check the baud rate")
    assert "armctl scan --port DEV" in describe_result(COMM_RX_TIMEOUT)
    assert describe_result(COMM_PORT_BUSY) == ("[TxRxResult] Port is in use! (the port is in use: another "
                                               "program or thread is talking on it; close it and retry)")
    assert describe_packet_error(0x87) == ("[RxPacketError] Writing or Reading is not available to target "
                                           "address! (the register cannot be accessed: read-only, or an EEPROM "
                                           "register while torque is on); alert bit set: the servo has a "
                                           "hardware error")
    assert describe_hardware_error(0b100100)[0] == ("overheating", "overload")


def test_scan_refuses_a_baud_rate_the_sdk_cannot_set(capsys):
    assert main(["scan", "--port", "/dev/nonexistent-dxl", "--baud", "12345"]) == 2
    assert "baud rate 12345 is not one the Dynamixel SDK supports" in capsys.readouterr().err


USABLE = "9600, 57600, 115200, 1000000, 2000000, 3000000, 4000000"


def test_scan_checks_every_rate_before_it_opens_the_port(capsys):
    assert main(["scan", "--port", "/dev/nonexistent-dxl", "--baud", "1000000", "4500000"]) == 2
    assert capsys.readouterr().err == (
        "armctl scan: baud rate 4500000 is not one the Dynamixel SDK supports and a Dynamixel X-series servo "
        f"can be set to; use one of {USABLE}\n")


def test_scan_tries_every_usable_rate_by_default(capsys):
    with pytest.raises(SystemExit):
        main(["scan", "--help"])
    assert f"(default: {USABLE.replace(',', '')})" in " ".join(capsys.readouterr().out.split())


def test_run_refuses_a_baud_rate_the_servos_cannot_use_before_connecting(capsys):
    assert main(["run", "wave", "--arm", "armctl-4", "--port", "/dev/nonexistent-dxl", "--baud", "4500000"]) == 2
    assert capsys.readouterr().err.splitlines()[-1] == (
        f"baud rate 4500000 is not one the Dynamixel SDK supports and XM430-W350 can be set to; use one of {USABLE}")


def test_the_bus_refuses_a_baud_rate_the_servos_cannot_use():
    with pytest.raises(InputError, match=f"XL330-M288 can be set to; use one of {USABLE}$"):
        dynamixel_bus.DynamixelBus("/dev/nonexistent-dxl", 4500000, models=[MODELS_BY_NAME["XL330-M288"]]).open()


def test_scan_of_a_silent_bus_says_what_to_check(capsys):
    removed = Faults(removals=tuple(ServoRemoval(j.servo.id, 0.0) for j in ARM4.joints))
    with VirtualBus(ARM4, faults=removed) as bus:
        time.sleep(0.01)
        assert main(["scan", "--port", bus.port, "--baud", "1000000"]) == 1
    assert "no servo answered on /dev/" in capsys.readouterr().err
