"""ROBOTIS's Protocol 2.0 example programs, unattended, against `armctl emulate`.

DynamixelSDK's python/tests/protocol2_0/ programs (ping, broadcast_ping, read_write,
sync_read_write, bulk_read_write, fast_sync_read, fast_bulk_read, indirect_address,
clear_multi_turn, reboot, factory_reset) are the first thing a user runs on a new bus. Each
test below does what one of them does, through the real dynamixel-sdk and the real
`armctl emulate --arm armctl-4` (MuJoCo) in its own process, with the key presses replaced
by waiting on the servo's registers, and checks the result the e-manual predicts. Servos: ids 1-4,
XM430-W350 (Model Number 1020, firmware 45), 1 Mbit/s, joint ranges ±150°, ±110°, ±150°, ±145°
(ticks 341..3755 for ids 1 and 3, 796..3300 for id 2; the table stops a shoulder pitch much
above 2048, and a joint held against it overloads).
"""

import subprocess
import sys
from pathlib import Path

import dynamixel_sdk.port_handler
import pytest
from dynamixel_sdk import (
    COMM_SUCCESS, GroupBulkRead, GroupBulkWrite, GroupSyncRead, GroupSyncWrite, PacketHandler, PortHandler,
)

from test_bus import to_signed32, wait_for

REPO = Path(__file__).resolve().parents[2]
OPERATING_MODE, BAUD_RATE, HOMING_OFFSET, TORQUE, LED = 11, 8, 20, 64, 65
GOAL, MOVING, PRESENT = 116, 122, 132
INDIRECT_ADDRESS_1, INDIRECT_DATA_1 = 168, 224
RESULT_FAIL = 1
THRESHOLD = 20  # [ticks] the examples' DXL_MOVING_STATUS_THRESHOLD
EXTENDED_POSITION = 4


@pytest.fixture(scope="module")
def emulate():
    process = subprocess.Popen([sys.executable, "-m", "armctl", "emulate", "--arm", "armctl-4"],
                               cwd=REPO,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        port = process.stdout.readline().strip()
        assert port.startswith("/dev/"), process.stderr.read()
        with pytest.MonkeyPatch.context() as patch:  # a patient SDK: the machine may be loaded
            patch.setattr(dynamixel_sdk.port_handler, "LATENCY_TIMER", 100)
            yield port
    finally:
        process.terminate()
        assert process.wait(timeout=10) == 0


@pytest.fixture
def dxl(emulate):
    """(port handler, packet handler) at the arm's 1 Mbit/s, as each example opens them."""
    port = PortHandler(emulate)
    assert port.openPort() and port.setBaudRate(1_000_000)
    yield port, PacketHandler(2.0)
    port.closePort()


def ok(result):
    """An SDK TxRx result without data: success and no error in the status packet."""
    assert tuple(result) == (COMM_SUCCESS, 0), result


def near(ph, port, servo_id, goal):
    return abs(to_signed32(ph.read4ByteTxRx(port, servo_id, PRESENT)[0]) - goal) <= THRESHOLD


def test_ping(dxl):
    port, ph = dxl
    assert ph.ping(port, 1) == (1020, COMM_SUCCESS, 0)


def test_broadcast_ping(dxl):
    port, ph = dxl
    found, result = ph.broadcastPing(port)
    assert result == COMM_SUCCESS and found == {i: [1020, 45] for i in (1, 2, 3, 4)}


def test_read_write(dxl):
    port, ph = dxl
    ok(ph.write1ByteTxRx(port, 1, TORQUE, 1))
    for goal in (1000, 3000):
        ok(ph.write4ByteTxRx(port, 1, GOAL, goal))
        assert wait_for(lambda: near(ph, port, 1, goal), timeout=20.0)
    ok(ph.write1ByteTxRx(port, 1, TORQUE, 0))


def test_sync_read_write(dxl):
    port, ph = dxl
    for servo_id in (1, 2):
        ok(ph.write1ByteTxRx(port, servo_id, TORQUE, 1))
    writer, reader = GroupSyncWrite(port, ph, GOAL, 4), GroupSyncRead(port, ph, PRESENT, 4)
    goals = {1: 1500, 2: 1600}  # shoulder pitch below 2048 lifts the arm (above it, into the table)
    for servo_id, goal in goals.items():
        assert writer.addParam(servo_id, list(goal.to_bytes(4, "little"))) and reader.addParam(servo_id)
    assert writer.txPacket() == COMM_SUCCESS

    def arrived():
        assert reader.txRxPacket() == COMM_SUCCESS
        return all(abs(reader.getData(i, PRESENT, 4) - goal) <= THRESHOLD for i, goal in goals.items())

    assert wait_for(arrived, timeout=20.0)


def test_bulk_read_write(dxl):
    port, ph = dxl
    ok(ph.write1ByteTxRx(port, 1, TORQUE, 1))
    writer, reader = GroupBulkWrite(port, ph), GroupBulkRead(port, ph)
    assert writer.addParam(1, GOAL, 4, list((2048).to_bytes(4, "little"))) and writer.addParam(2, LED, 1, [1])
    assert writer.txPacket() == COMM_SUCCESS
    assert reader.addParam(1, PRESENT, 4) and reader.addParam(2, LED, 1)

    def arrived():
        assert reader.txRxPacket() == COMM_SUCCESS
        assert reader.isAvailable(2, LED, 1) and reader.getData(2, LED, 1) == 1
        return abs(reader.getData(1, PRESENT, 4) - 2048) <= THRESHOLD

    assert wait_for(arrived, timeout=20.0)


def test_fast_sync_read(dxl):
    port, ph = dxl
    reader = GroupSyncRead(port, ph, PRESENT, 4)
    assert reader.addParam(1) and reader.addParam(2)
    assert reader.fastSyncRead() == COMM_SUCCESS  # one combined status packet (firmware 45: has it)
    for servo_id in (1, 2):
        assert abs(reader.getData(servo_id, PRESENT, 4) - to_signed32(ph.read4ByteTxRx(port, servo_id, PRESENT)[0])) \
            <= THRESHOLD


def test_fast_bulk_read(dxl):
    port, ph = dxl
    reader = GroupBulkRead(port, ph)
    assert reader.addParam(1, PRESENT, 4) and reader.addParam(2, PRESENT, 4)
    assert reader.fastBulkRead() == COMM_SUCCESS
    assert all(341 <= reader.getData(i, PRESENT, 4) <= 3755 for i in (1, 2))


def test_indirect_address(dxl):
    """Goal Position + LED behind Indirect Data 1..5, Moving + Present Position behind 6..10."""
    port, ph = dxl
    ok(ph.write1ByteTxRx(port, 3, TORQUE, 0))  # the Indirect Addresses are locked while torque is on
    targets = [GOAL, GOAL + 1, GOAL + 2, GOAL + 3, LED, MOVING, PRESENT, PRESENT + 1, PRESENT + 2, PRESENT + 3]
    for i, target in enumerate(targets):
        ok(ph.write2ByteTxRx(port, 3, INDIRECT_ADDRESS_1 + 2 * i, target))
    ok(ph.write1ByteTxRx(port, 3, TORQUE, 1))
    writer, reader = GroupSyncWrite(port, ph, INDIRECT_DATA_1, 5), GroupSyncRead(port, ph, INDIRECT_DATA_1 + 5, 5)
    for goal, led in ((1200, 1), (2800, 0)):
        assert writer.addParam(3, list(goal.to_bytes(4, "little")) + [led]) and writer.txPacket() == COMM_SUCCESS
        writer.clearParam()
        assert ph.read1ByteTxRx(port, 3, LED)[0] == led and ph.read4ByteTxRx(port, 3, GOAL)[0] == goal
        reader.clearParam()
        assert reader.addParam(3)

        def arrived():
            assert reader.txRxPacket() == COMM_SUCCESS
            moving, present = reader.getData(3, INDIRECT_DATA_1 + 5, 1), reader.getData(3, INDIRECT_DATA_1 + 6, 4)
            return moving == 0 and abs(present - goal) <= THRESHOLD

        assert wait_for(arrived, timeout=20.0)
    ok(ph.write1ByteTxRx(port, 3, TORQUE, 0))


def test_clear_multi_turn(dxl):
    """Extended Position Mode; Clear refused while moving, then Present Position back into one turn.

    The arm's joint cannot turn more than once, so two turns of Homing Offset stand in for the
    example's many revolutions (Present Position = actual position + Homing Offset).
    """
    port, ph = dxl
    ok(ph.write1ByteTxRx(port, 4, TORQUE, 0))
    ok(ph.write1ByteTxRx(port, 4, OPERATING_MODE, EXTENDED_POSITION))
    ok(ph.write4ByteTxRx(port, 4, HOMING_OFFSET, 2 * 4096))
    ok(ph.write1ByteTxRx(port, 4, TORQUE, 1))
    start = to_signed32(ph.read4ByteTxRx(port, 4, PRESENT)[0])
    assert start > 4096
    ok(ph.write4ByteTxRx(port, 4, GOAL, start + 1000))
    assert wait_for(lambda: ph.read1ByteTxRx(port, 4, MOVING)[0] == 1, timeout=20.0)
    assert ph.clearMultiTurn(port, 4) == (COMM_SUCCESS, RESULT_FAIL)  # "while moving": refused
    present = to_signed32(ph.read4ByteTxRx(port, 4, PRESENT)[0])
    ok(ph.write4ByteTxRx(port, 4, GOAL, present))  # the example's stop: goal = present position
    positions = []

    def cleared():  # refused (Result Fail) for as long as the settling joint still reads Moving
        positions.append(to_signed32(ph.read4ByteTxRx(port, 4, PRESENT)[0]))
        result = tuple(ph.clearMultiTurn(port, 4))
        assert result in ((COMM_SUCCESS, 0), (COMM_SUCCESS, RESULT_FAIL)), result
        return result == (COMM_SUCCESS, 0)

    assert wait_for(lambda: ph.read1ByteTxRx(port, 4, MOVING)[0] == 0, timeout=20.0)
    assert wait_for(cleared, timeout=20.0)
    before = positions[-1]
    after = to_signed32(ph.read4ByteTxRx(port, 4, PRESENT)[0])
    assert 0 <= after < 4096 and abs(before - after - 2 * 4096) <= THRESHOLD  # Moving 0: it may still creep
    ok(ph.write1ByteTxRx(port, 4, TORQUE, 0))


def test_reboot(dxl):
    """RAM back to its defaults (torque off, LED off), EEPROM kept."""
    port, ph = dxl
    ok(ph.write1ByteTxRx(port, 4, LED, 1))
    ok(ph.write1ByteTxRx(port, 4, TORQUE, 1))
    ok(ph.reboot(port, 4))
    assert wait_for(lambda: ph.ping(port, 4)[1] == COMM_SUCCESS)
    assert [ph.read1ByteTxRx(port, 4, a)[0] for a in (TORQUE, LED)] == [0, 0]
    assert ph.read1ByteTxRx(port, 4, BAUD_RATE)[0] == 3  # EEPROM: still 1 Mbit/s


def test_factory_reset(dxl):
    """Option 0x01 (all but the ID): the servo comes back at 57 600 bit/s (Baud Rate 1); set it back."""
    port, ph = dxl
    ok(ph.write1ByteTxRx(port, 2, TORQUE, 0))
    ok(ph.factoryReset(port, 2, 0x01))
    assert port.setBaudRate(57_600)
    assert ph.read1ByteTxRx(port, 2, BAUD_RATE) == (1, COMM_SUCCESS, 0)
    ok(ph.write1ByteTxRx(port, 2, BAUD_RATE, 3))  # answered at 57 600, then listening at 1 Mbit/s
    assert port.setBaudRate(1_000_000)
    assert ph.read1ByteTxRx(port, 2, BAUD_RATE) == (3, COMM_SUCCESS, 0)
