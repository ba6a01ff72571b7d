"""The virtual servo bus, driven by the real dynamixel-sdk over a pseudo-terminal.

The SDK is used unpatched, so values containing FF FF FD are written with this project's
own codec (the SDK 4.1.0 sends them unstuffed). The emulator runs on the wall clock:
moves are kept short (a few hundred ms).
"""

import os
import select
import termios
import time
from pathlib import Path

import numpy as np
import pytest
from dynamixel_sdk import (
    COMM_RX_TIMEOUT, COMM_SUCCESS, GroupBulkRead, GroupBulkWrite, GroupSyncRead, GroupSyncWrite,
)

from conftest import mixed_arm

from armctl.config import find_arm, load_arm
from armctl.errors import HardwareError
from armctl.dynamixel.table import MODELS_BY_NAME
from armctl.hardware.profile import ProfileBackend
from armctl.dynamixel.codec import Instruction, instruction_packet, parse_packets
from armctl.emulator import ErrorInjection, Faults, ServoRemoval, VirtualBus
from armctl.dynamixel.units import radians_to_ticks

GOAL, PRESENT, TORQUE, LED, HW_ERROR = 116, 132, 64, 65, 70
ACCESS, DATA_RANGE, DATA_LENGTH, DATA_LIMIT, RESULT_FAIL, INSTRUCTION_ERROR = 7, 4, 5, 6, 1, 2
REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def bus():
    with VirtualBus(mixed_arm()) as b:
        yield b


def to_signed32(value: int) -> int:
    return value - (1 << 32) if value >= 1 << 31 else value


def wait_for(condition, timeout=2.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.01)
    return False


def open_client(bus, speed=termios.B1000000) -> int:
    """The bus's pty opened as a raw client at `speed` (the arm's 1 Mbit/s by default)."""
    fd = os.open(bus.port, os.O_RDWR | os.O_NOCTTY)
    attrs = termios.tcgetattr(fd)
    attrs[4] = attrs[5] = speed
    termios.tcsetattr(fd, termios.TCSANOW, attrs)
    return fd


def raw_exchange(bus, packet: bytes, wait=0.05) -> list:
    """Write bytes to the bus as a client and collect the packets that come back."""
    fd = open_client(bus)
    try:
        os.write(fd, packet)
        data = b""
        deadline = time.monotonic() + wait
        while time.monotonic() < deadline:
            ready, _, _ = select.select([fd], [], [], 0.005)
            if ready:
                data += os.read(fd, 4096)
        return parse_packets(data)
    finally:
        os.close(fd)


def test_ping_gives_model_number_and_firmware(bus, sdk):
    port, ph = sdk(bus)
    assert ph.ping(port, 1) == (1020, COMM_SUCCESS, 0)
    assert ph.ping(port, 3) == (1200, COMM_SUCCESS, 0)
    assert ph.ping(port, 9)[1] == COMM_RX_TIMEOUT
    assert ph.read1ByteTxRx(port, 3, 6) == (46, COMM_SUCCESS, 0)  # XL330: fast sync read from v46


def test_broadcast_ping_answers_in_id_order(bus, sdk):
    port, ph = sdk(bus)
    found, result = ph.broadcastPing(port)
    assert result == COMM_SUCCESS
    assert found == {1: [1020, 45], 2: [1060, 45], 3: [1200, 46]}
    replies = raw_exchange(bus, instruction_packet(0xFE, Instruction.PING))
    assert [p.id for p in replies] == [1, 2, 3]


@pytest.mark.parametrize("address, size, value", [(LED, 1, 1), (84, 2, 1234), (112, 4, 30000)])
def test_write_and_read_back_every_register_size(bus, sdk, address, size, value):
    port, ph = sdk(bus)
    write = {1: ph.write1ByteTxRx, 2: ph.write2ByteTxRx, 4: ph.write4ByteTxRx}[size]
    read = {1: ph.read1ByteTxRx, 2: ph.read2ByteTxRx, 4: ph.read4ByteTxRx}[size]
    assert write(port, 1, address, value) == (COMM_SUCCESS, 0)
    assert read(port, 1, address) == (value, COMM_SUCCESS, 0)
    assert bus.servo(1).table[address: address + size] == value.to_bytes(size, "little")


def test_signed_register_round_trip(bus, sdk):
    port, ph = sdk(bus)
    assert ph.write4ByteTxRx(port, 2, 20, (-1000) & 0xFFFFFFFF) == (COMM_SUCCESS, 0)  # Homing Offset
    value, result, _ = ph.read4ByteTxRx(port, 2, 20)
    assert (to_signed32(value), result) == (-1000, COMM_SUCCESS)
    assert bus.servo(2).get("Homing_Offset") == -1000


def test_eeprom_is_locked_while_torque_is_on(bus, sdk):
    port, ph = sdk(bus)
    assert ph.write1ByteTxRx(port, 1, TORQUE, 1) == (COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 1, 11, 4) == (COMM_SUCCESS, ACCESS)  # Operating Mode
    assert ph.read1ByteTxRx(port, 1, 11)[0] == 3
    assert ph.write1ByteTxRx(port, 1, TORQUE, 0) == (COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 1, 11, 4) == (COMM_SUCCESS, 0)


def test_write_errors_range_limit_length_access(bus, sdk):
    port, ph = sdk(bus)
    assert ph.write4ByteTxRx(port, 1, GOAL, 5000) == (COMM_SUCCESS, DATA_LIMIT)  # > Max Position Limit
    assert ph.write4ByteTxRx(port, 1, 48, 3000) == (COMM_SUCCESS, 0)  # lower the limit ...
    assert ph.write4ByteTxRx(port, 1, GOAL, 3001) == (COMM_SUCCESS, DATA_LIMIT)  # ... and it applies
    assert ph.write4ByteTxRx(port, 1, 104, 201) == (COMM_SUCCESS, DATA_LIMIT)  # Goal Velocity > limit 200
    assert ph.write1ByteTxRx(port, 1, 9, 255) == (COMM_SUCCESS, DATA_RANGE)  # Return Delay 0..254
    assert ph.write1ByteTxRx(port, 1, GOAL, 1) == (COMM_SUCCESS, DATA_LENGTH)  # 1 byte of a 4-byte item
    assert ph.write4ByteTxRx(port, 1, PRESENT, 1) == (COMM_SUCCESS, ACCESS)  # read-only
    assert ph.write1ByteTxRx(port, 1, 14, 1) == (COMM_SUCCESS, ACCESS)  # undefined address
    assert ph.write2ByteTxRx(port, 2, 38, 100)[1] == ACCESS  # XL430 has no Current Limit
    assert ph.read2ByteTxRx(port, 1, 700)[1:] == (COMM_SUCCESS, ACCESS)  # beyond the table


def test_sync_write_then_sync_read(bus, sdk):
    port, ph = sdk(bus)
    writer = GroupSyncWrite(port, ph, GOAL, 4)
    for servo_id, goal in [(1, 1000), (2, 2000), (3, 3000)]:
        assert writer.addParam(servo_id, list(goal.to_bytes(4, "little")))
    assert writer.txPacket() == COMM_SUCCESS
    reader = GroupSyncRead(port, ph, GOAL, 4)
    for servo_id in (1, 2, 3):
        reader.addParam(servo_id)
    assert reader.txRxPacket() == COMM_SUCCESS
    assert [reader.getData(i, GOAL, 4) for i in (1, 2, 3)] == [1000, 2000, 3000]
    assert bus.stats() == {"SYNC_WRITE": 1, "SYNC_READ": 1}


def test_fast_sync_read_with_the_unpatched_sdk(bus, sdk):
    port, ph = sdk(bus)
    for servo_id, goal in [(1, 1500), (2, 2500), (3, 3500)]:
        assert ph.write4ByteTxRx(port, servo_id, GOAL, goal) == (COMM_SUCCESS, 0)
    reader = GroupSyncRead(port, ph, GOAL, 4)
    for servo_id in (3, 1, 2):
        reader.addParam(servo_id)
    assert reader.fastSyncRead() == COMM_SUCCESS
    assert [reader.getData(i, GOAL, 4) for i in (1, 2, 3)] == [1500, 2500, 3500]
    replies = raw_exchange(bus, instruction_packet(0xFE, Instruction.FAST_SYNC_READ, bytes([GOAL, 0, 4, 0, 3, 1])))
    assert len(replies) == 1 and replies[0].id == 0xFE  # one combined status packet
    params = replies[0].params  # after the first ERR: ID, DATA, CRC, then ERR, ID, DATA, CRC
    assert params[0] == 3 and params[1:5] == (3500).to_bytes(4, "little")
    assert params[7:9] == bytes([0, 1]) and params[9:13] == (1500).to_bytes(4, "little")


def test_one_sync_write_and_one_fast_sync_read_per_cycle_are_counted(bus, sdk):
    port, ph = sdk(bus)
    writer = GroupSyncWrite(port, ph, GOAL, 4)
    reader = GroupSyncRead(port, ph, PRESENT, 4)
    for servo_id in (1, 2, 3):
        writer.addParam(servo_id, list((2048).to_bytes(4, "little")))
        reader.addParam(servo_id)
    bus.reset_stats()
    for _ in range(5):
        assert writer.txPacket() == COMM_SUCCESS
        assert reader.fastSyncRead() == COMM_SUCCESS
    assert bus.stats() == {"SYNC_WRITE": 5, "FAST_SYNC_READ": 5}


def test_bulk_write_then_bulk_read(bus, sdk):
    port, ph = sdk(bus)
    writer = GroupBulkWrite(port, ph)
    assert writer.addParam(1, LED, 1, [1])
    assert writer.addParam(2, 112, 4, list((777).to_bytes(4, "little")))
    assert writer.txPacket() == COMM_SUCCESS
    reader = GroupBulkRead(port, ph)
    assert reader.addParam(1, LED, 1) and reader.addParam(2, 112, 4) and reader.addParam(3, 0, 2)
    assert reader.txRxPacket() == COMM_SUCCESS
    assert (reader.getData(1, LED, 1), reader.getData(2, 112, 4), reader.getData(3, 0, 2)) == (1, 777, 1200)


def test_reg_write_waits_for_action(bus, sdk):
    port, ph = sdk(bus)
    assert ph.regWriteTxRx(port, 1, LED, 1, [1]) == (COMM_SUCCESS, 0)
    assert ph.read1ByteTxRx(port, 1, LED)[0] == 0
    assert ph.read1ByteTxRx(port, 1, 69)[0] == 1  # Registered Instruction
    assert ph.action(port, 0xFE) == COMM_SUCCESS
    assert wait_for(lambda: bus.servo(1).get("LED") == 1)
    assert ph.read1ByteTxRx(port, 1, 69)[0] == 0
    replies = raw_exchange(bus, instruction_packet(1, Instruction.ACTION))  # nothing registered
    assert [(p.id, p.error) for p in replies] == [(1, INSTRUCTION_ERROR)]


def test_reboot_resets_ram_and_keeps_eeprom(bus, sdk):
    port, ph = sdk(bus)
    assert ph.write1ByteTxRx(port, 1, 9, 10) == (COMM_SUCCESS, 0)  # Return Delay (EEPROM)
    assert ph.write1ByteTxRx(port, 1, LED, 1) == (COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 1, TORQUE, 1) == (COMM_SUCCESS, 0)
    assert ph.reboot(port, 1) == (COMM_SUCCESS, 0)
    assert [ph.read1ByteTxRx(port, 1, a)[0] for a in (LED, TORQUE, 9)] == [0, 0, 10]


def test_unknown_instruction_gets_an_instruction_error(bus):
    replies = raw_exchange(bus, instruction_packet(2, 0x7F))
    assert [(p.id, p.error) for p in replies] == [(2, INSTRUCTION_ERROR)]
    assert bus.stats() == {"UNKNOWN_0x7F": 1}


def test_corrupted_packet_is_ignored(bus, sdk):
    port, ph = sdk(bus)
    bad = bytearray(instruction_packet(1, Instruction.PING))
    bad[-1] ^= 0x01
    assert port.writePort(bytes(bad)) == len(bad)
    port.setPacketTimeout(11)
    assert ph.rxPacket(port, False)[1] == COMM_RX_TIMEOUT  # the servo stays silent
    assert ph.ping(port, 1)[1] == COMM_SUCCESS
    assert bus.stats() == {"crc_failures": 1, "PING": 1}


def test_status_return_level_decides_what_is_answered(bus, sdk):
    port, ph = sdk(bus)
    # the level is applied before the reply is decided: this write itself goes unanswered
    assert ph.write1ByteTxRx(port, 1, 68, 1)[0] == COMM_RX_TIMEOUT  # reads and pings only
    assert bus.servo(1).status_return_level == 1
    assert ph.write1ByteTxRx(port, 1, LED, 1)[0] == COMM_RX_TIMEOUT
    assert ph.read1ByteTxRx(port, 1, LED) == (1, COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 1, 68, 0)[0] == COMM_RX_TIMEOUT  # pings only
    assert ph.read1ByteTxRx(port, 1, LED)[1] == COMM_RX_TIMEOUT
    assert ph.ping(port, 1)[1] == COMM_SUCCESS


def test_byte_stuffing_in_and_out(bus, sdk):
    port, ph = sdk(bus)
    assert ph.write1ByteTxRx(port, 1, 11, 4) == (COMM_SUCCESS, 0)  # extended position: no limit check
    value = int.from_bytes(b"\xff\xff\xfd\xff", "little", signed=True)  # -131073: FF FF FD on the wire
    write = instruction_packet(1, Instruction.WRITE, bytes([GOAL, 0]) + b"\xff\xff\xfd\xff")
    assert b"\xff\xff\xfd\xfd" in write  # our codec stuffs the instruction ...
    assert [(p.id, p.error) for p in raw_exchange(bus, write)] == [(1, 0)]
    assert bus.servo(1).get("Goal_Position") == value  # ... and the servo de-stuffed it
    read = instruction_packet(1, Instruction.READ, bytes([GOAL, 0, 4, 0]))
    fd = open_client(bus)
    try:
        os.write(fd, read)
        time.sleep(0.05)
        raw = os.read(fd, 4096)
    finally:
        os.close(fd)
    assert raw[5] == 9 and b"\xff\xff\xfd\xfd" in raw  # the reply is stuffed, LEN counts it
    got, result, error = ph.read4ByteTxRx(port, 1, GOAL)  # the SDK de-stuffs normal replies
    assert (to_signed32(got), result, error) == (value, COMM_SUCCESS, 0)


def test_dropped_replies_are_seeded_and_counted(sdk):
    with VirtualBus(mixed_arm(), faults=Faults(drop=0.3, seed=7)) as bus:
        port, ph = sdk(bus)
        failures = [ph.ping(port, 1)[1] != COMM_SUCCESS for _ in range(15)]
        assert sum(failures) == bus.stats()["dropped"] and 0 < sum(failures) < 15
    with VirtualBus(mixed_arm(), faults=Faults(drop=0.3, seed=7)) as again:
        port, ph = sdk(again)
        assert [ph.ping(port, 1)[1] != COMM_SUCCESS for _ in range(15)] == failures  # same seed, same drops


def test_corrupted_replies_fail_the_crc(sdk):
    with VirtualBus(mixed_arm(), faults=Faults(corrupt=1.0)) as bus:
        port, ph = sdk(bus)
        assert ph.ping(port, 1)[1] != COMM_SUCCESS
        assert bus.stats()["corrupted"] == 1


def test_removed_servo_stops_answering(sdk):
    faults = Faults(removals=(ServoRemoval(3, at=0.0),))
    with VirtualBus(mixed_arm(), faults=faults) as bus:
        port, ph = sdk(bus)
        assert wait_for(lambda: ph.ping(port, 3)[1] == COMM_RX_TIMEOUT)
        assert ph.ping(port, 1)[1] == COMM_SUCCESS
        reader = GroupSyncRead(port, ph, 0, 2)
        for servo_id in (1, 2, 3):
            reader.addParam(servo_id)
        assert reader.txRxPacket() == COMM_RX_TIMEOUT  # the SDK fails the group on the first silent servo
        sync_read = instruction_packet(0xFE, Instruction.SYNC_READ, bytes([0, 0, 2, 0, 1, 3, 2]))
        assert [p.id for p in raw_exchange(bus, sync_read)] == [1, 2]  # the others did answer
        port.is_using = False
        fast = GroupSyncRead(port, ph, 0, 2)
        for servo_id in (1, 3, 2):
            fast.addParam(servo_id)
        assert fast.fastSyncRead() != COMM_SUCCESS  # servo 2 waits for 3's part: the reply is cut short


def test_hardware_error_bit_alerts_and_turns_torque_off(bus, sdk):
    port, ph = sdk(bus)
    assert ph.write1ByteTxRx(port, 2, TORQUE, 1) == (COMM_SUCCESS, 0)
    bus.raise_error(2, 5)  # overload: in Shutdown's default bits
    assert wait_for(lambda: bus.servo(2).table[HW_ERROR] == 0x20)
    assert ph.ping(port, 2) == (1060, COMM_SUCCESS, 0x80)  # alert bit in every status packet
    assert ph.read1ByteTxRx(port, 2, HW_ERROR) == (0x20, COMM_SUCCESS, 0x80)
    assert ph.read1ByteTxRx(port, 2, TORQUE)[0] == 0
    assert ph.write1ByteTxRx(port, 2, TORQUE, 1) == (COMM_SUCCESS, 0x80 | RESULT_FAIL)
    assert ph.reboot(port, 2) == (COMM_SUCCESS, 0x80)
    assert ph.read1ByteTxRx(port, 2, HW_ERROR) == (0, COMM_SUCCESS, 0)


def test_error_injection_at_a_time(sdk):
    with VirtualBus(mixed_arm(), faults=Faults(errors=(ErrorInjection(1, 2, at=0.2),))) as bus:
        port, ph = sdk(bus)
        assert ph.read1ByteTxRx(port, 1, HW_ERROR) == (0, COMM_SUCCESS, 0)
        assert wait_for(lambda: ph.read1ByteTxRx(port, 1, HW_ERROR)[0] == 0x04)  # overheating
        assert bus.now() >= 0.2
    with pytest.raises(ValueError, match=r"hardware error bit must be one of \[0, 2, 3, 4, 5\]"):
        ErrorInjection(1, 1)


def test_overload_raises_bit_5_after_the_configured_time(sdk):
    arm = mixed_arm()
    load = [5.0, 4.0, 0.3]  # [N m] 1: above the XM430-W350's 4.1 N m stall torque; 3: below 0.52
    overload_time = 0.2
    with VirtualBus(arm, backend=ProfileBackend(arm, load=load), overload_time=overload_time) as bus:
        port, ph = sdk(bus)
        assert ph.write1ByteTxRx(port, 3, TORQUE, 1) == (COMM_SUCCESS, 0)  # below stall: never overloaded
        start = bus.now()
        assert ph.write1ByteTxRx(port, 1, TORQUE, 1) == (COMM_SUCCESS, 0)
        assert wait_for(lambda: bus.servo(1).table[HW_ERROR] == 0x20)
        assert bus.now() - start >= overload_time
        assert ph.read1ByteTxRx(port, 1, TORQUE) == (0, COMM_SUCCESS, 0x80)  # torque went off
        assert wait_for(lambda: bus.servo(1).get("Present_Current") == 0)  # and with it the effort (next update)
        assert bus.servo(3).table[HW_ERROR] == 0 and bus.servo(3).torque_on
        current = ph.read2ByteTxRx(port, 3, 126)[0]  # XL330: 0.3 / 0.52 N m of its 1.47 A stall, 1 mA units
        assert current == round(0.3 / 0.52 * 1.47 / 0.001)
        assert bus.servo(2).get("Present_Load") == 0  # torque off: an ideal limp joint holds nothing


def test_overload_of_a_blocked_simulated_joint(sdk):
    from armctl.hardware.mujoco.backend import MujocoBackend

    arm = load_arm(find_arm("armctl-4"))
    with VirtualBus(arm, backend=MujocoBackend(arm), overload_time=0.2) as bus:
        backend = bus.backend  # the simulation, as the bus's process drives it
        backend.block_joint("shoulder_yaw", -0.05, 0.05)  # an obstacle in the way
        port, ph = sdk(bus)
        assert ph.write1ByteTxRx(port, 1, TORQUE, 1) == (COMM_SUCCESS, 0)
        start = bus.now()
        assert ph.write4ByteTxRx(port, 1, GOAL, radians_to_ticks(0.5)) == (COMM_SUCCESS, 0)
        assert wait_for(lambda: bus.servo(1).table[HW_ERROR] == 0x20, timeout=3.0)
        assert bus.now() - start >= 0.2
        assert ph.read1ByteTxRx(port, 1, TORQUE) == (0, COMM_SUCCESS, 0x80)
        assert not backend.enabled()[0]


def test_ideal_servo_moves_to_goal_with_offset_and_direction(bus, sdk):
    port, ph = sdk(bus)
    joint = bus.arm.joints[1]  # mirrored, offset 0.2 rad
    start = ph.read4ByteTxRx(port, 2, PRESENT)[0]
    assert start == radians_to_ticks(0.0, offset=0.2, direction=-1)
    target = 0.5  # [rad] joint angle
    goal = radians_to_ticks(target, offset=joint.servo.offset, direction=joint.servo.direction)
    assert ph.write1ByteTxRx(port, 2, TORQUE, 1) == (COMM_SUCCESS, 0)
    assert ph.write4ByteTxRx(port, 2, GOAL, goal) == (COMM_SUCCESS, 0)
    def at_rest():
        return ph.read4ByteTxRx(port, 2, PRESENT)[0] == goal and ph.read4ByteTxRx(port, 2, 128)[0] == 0

    assert wait_for(at_rest, timeout=2.0)
    assert abs(bus.backend.read().position[1] - target) < 2 * np.pi / 4096


def test_present_velocity_follows_the_profile(bus, sdk):
    port, ph = sdk(bus)
    assert ph.write1ByteTxRx(port, 1, TORQUE, 1) == (COMM_SUCCESS, 0)
    assert ph.write4ByteTxRx(port, 1, GOAL, 2048 + 1500) == (COMM_SUCCESS, 0)
    model = MODELS_BY_NAME["XM430-W350"]
    vmax = model.max_velocity / model.velocity_unit  # [LSB] factory Profile Velocity 0: no profile, full speed
    speeds = []
    for _ in range(20):
        speeds.append(to_signed32(ph.read4ByteTxRx(port, 1, 128)[0]))
        time.sleep(0.01)
    assert max(speeds) > 0.5 * vmax and max(speeds) <= vmax + 1


def test_mujoco_backed_servo_moves_toward_goal(sdk):
    from armctl.hardware.mujoco.backend import MujocoBackend

    arm = load_arm(find_arm("armctl-4"))
    with VirtualBus(arm, backend=MujocoBackend(arm)) as bus:
        port, ph = sdk(bus)
        goal = radians_to_ticks(0.4)
        assert ph.write1ByteTxRx(port, 1, TORQUE, 1) == (COMM_SUCCESS, 0)  # shoulder yaw: no gravity load
        assert ph.write4ByteTxRx(port, 1, GOAL, goal) == (COMM_SUCCESS, 0)
        assert wait_for(lambda: abs(to_signed32(ph.read4ByteTxRx(port, 1, PRESENT)[0]) - goal) <= 10, timeout=3.0)
        assert abs(bus.backend.read().position[0] - 0.4) < 0.03  # the simulated servo may still ring
        assert bus.backend.now() == pytest.approx(bus.now(), abs=0.1)  # the simulation follows the wall clock


def test_mujoco_backed_bus_advances_to_a_time_within_the_step_tolerance():
    """MuJoCo counts a clock within 1e-6 timestep below a target as there and takes no step; the
    bus must still finish advancing (it once spun forever there and went silent mid-suite)."""
    import threading

    from armctl.emulator.server import BusServer
    from armctl.hardware.mujoco.backend import MujocoBackend

    arm = load_arm(find_arm("armctl-4"))
    backend = MujocoBackend(arm)
    bus = BusServer(arm, backend=backend)  # not started: this thread advances it
    with backend:
        backend.wait_until(0.1)
        target = backend.now() + 1e-9 * backend.model.opt.timestep
        advancing = threading.Thread(target=bus._run_profiles, args=(target,), daemon=True)
        advancing.start()
        advancing.join(timeout=30.0)
        assert not advancing.is_alive()
        assert backend.now() == pytest.approx(target, abs=1e-6 * backend.model.opt.timestep)


def test_return_delay_time_is_honoured(bus):
    """Ping round trips at Return Delay Time 0 and 254 (508 us); the minimum drops load noise."""
    servo = bus.servo(1)
    times = {0: [], 254: []}
    fd = open_client(bus)
    try:
        for _ in range(5):
            for units in times:
                servo.set("Return_Delay_Time", units)  # then pings back to back: none waits for the setting
                for _ in range(6):
                    start = time.perf_counter()
                    os.write(fd, instruction_packet(1, Instruction.PING))
                    got = b""
                    while len(got) < 14:
                        select.select([fd], [], [], 0.1)
                        got += os.read(fd, 64)
                    times[units].append(time.perf_counter() - start)
    finally:
        os.close(fd)
    assert 0.35e-3 < min(times[254]) - min(times[0]) < 2e-3


def test_bus_refuses_a_backend_of_other_joints():
    other = load_arm(find_arm("armctl-4"))
    with pytest.raises(HardwareError, match=r"the backend's joints shoulder_yaw, .* are not the arm's j0, j1, j2"):
        VirtualBus(mixed_arm(), backend=ProfileBackend(other))


def test_faults_validate_their_values():
    with pytest.raises(ValueError, match=r"drop must be a fraction in \[0, 1\], got 1.5"):
        Faults(drop=1.5)
    with pytest.raises(ValueError, match=r"latency must be >= 0 s, got -1"):
        Faults(latency=-1)


def test_fast_bulk_read_with_the_unpatched_sdk(bus, sdk):
    port, ph = sdk(bus)
    assert ph.write4ByteTxRx(port, 2, 112, 1234) == (COMM_SUCCESS, 0)
    reader = GroupBulkRead(port, ph)
    # SDK 4.1.0 finds each id in its parameter list with list.index(): no address or length
    # byte may equal an id, or it reads the wrong length
    assert reader.addParam(1, PRESENT, 4) and reader.addParam(2, 112, 4) and reader.addParam(3, 128, 4)
    assert reader.fastBulkRead() == COMM_SUCCESS
    assert [reader.getData(i, a, 4) for i, a in [(1, PRESENT), (2, 112), (3, 128)]] == [2048, 1234, 0]
    assert bus.stats() == {"WRITE": 1, "FAST_BULK_READ": 1}
    replies = raw_exchange(bus, instruction_packet(0xFE, Instruction.FAST_BULK_READ,
                                                   bytes([1, 0, 0, 2, 0, 3, 6, 0, 1, 0])))
    assert len(replies) == 1  # one combined packet: ID 1's model number, then ID 3's firmware
    assert replies[0].params[:3] == bytes([1, 0xFC, 0x03]) and replies[0].params[5:8] == bytes([0, 3, 46])


def test_factory_reset_keeps_the_id_when_asked(bus, sdk):
    port, ph = sdk(bus)
    assert ph.write1ByteTxRx(port, 2, 9, 3) == (COMM_SUCCESS, 0)
    assert ph.factoryReset(port, 2, 0x01) == (COMM_SUCCESS, 0)  # all but the ID: the baud rate too
    assert ph.ping(port, 2)[1] == COMM_RX_TIMEOUT  # it now listens at its factory 57 600 bit/s
    assert port.setBaudRate(57_600)
    assert ph.read1ByteTxRx(port, 2, 9) == (250, COMM_SUCCESS, 0)
    assert ph.factoryReset(port, 2, 0x07) == (COMM_SUCCESS, DATA_RANGE)  # no such option


def test_old_firmware_has_no_fast_sync_read(sdk):
    with VirtualBus(mixed_arm(), firmware={2: 44}) as bus:
        port, ph = sdk(bus)
        assert ph.ping(port, 2) == (1060, COMM_SUCCESS, 0) and ph.read1ByteTxRx(port, 2, 6)[0] == 44
        fast = GroupSyncRead(port, ph, 0, 2)
        for servo_id in (1, 2):
            fast.addParam(servo_id)
        assert fast.fastSyncRead() != COMM_SUCCESS
        port.is_using = False
        assert fast.txRxPacket() == COMM_SUCCESS  # plain Sync Read works on every firmware
        assert ph.reboot(port, 2) == (COMM_SUCCESS, 0) and ph.read1ByteTxRx(port, 2, 6)[0] == 44


def test_latency_fault_delays_every_reply(sdk):
    with VirtualBus(mixed_arm(), faults=Faults(latency=0.02)) as bus:
        port, ph = sdk(bus)
        start = time.perf_counter()
        assert ph.ping(port, 1)[1] == COMM_SUCCESS
        assert time.perf_counter() - start >= 0.02
