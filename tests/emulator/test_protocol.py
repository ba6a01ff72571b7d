"""The virtual bus's protocol against the e-manual, through the real dynamixel-sdk.

Each test states what the e-manual predicts (https://emanual.robotis.com/docs/en/dxl/protocol2/
for the instructions, the model pages' control tables for the registers) and checks the
servo's reply and registers; none depends on how fast the machine is: moves are waited for on
the Moving register, never on a clock.
"""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from dynamixel_sdk import COMM_RX_TIMEOUT, COMM_SUCCESS, GroupSyncRead, GroupSyncWrite

from conftest import mixed_arm
from test_bus import ACCESS, DATA_LENGTH, DATA_LIMIT, DATA_RANGE, GOAL, LED, PRESENT, RESULT_FAIL, TORQUE
from test_bus import to_signed32, wait_for

from armctl.dynamixel.table import DYNAMIC_LIMITS, MODELS_BY_NAME
from armctl.emulator import VirtualBus
from armctl.emulator.servo import VirtualServo

BAUD_RATE, RETURN_DELAY, OPERATING_MODE, HOMING_OFFSET, MOVING = 8, 9, 11, 20, 122
INDIRECT_ADDRESS_1, INDIRECT_DATA_1 = 168, 224  # X430/X540
XL330_INDIRECT_DATA_1 = 208  # 20 entries: addresses 168..206, data 208..227


@pytest.fixture
def bus():
    with VirtualBus(mixed_arm()) as b:  # servos 1 XM430-W350, 2 XL430-W250, 3 XL330-M288 at 1 Mbit/s
        yield b


# --- baud rate ----------------------------------------------------------------------------
def test_a_servo_hears_only_its_own_baud_rate(bus, sdk):
    port, ph = sdk(bus)
    assert port.setBaudRate(57_600)
    assert ph.ping(port, 1)[1] == COMM_RX_TIMEOUT  # Baud Rate (8) is 3 (1 Mbit/s): 57 600 is noise to it
    assert port.setBaudRate(1_000_000)
    assert ph.ping(port, 1) == (1020, COMM_SUCCESS, 0)


def test_a_written_baud_rate_applies_after_the_status_packet(bus, sdk):
    port, ph = sdk(bus)
    assert ph.read1ByteTxRx(port, 2, BAUD_RATE) == (3, COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 2, BAUD_RATE, 1) == (COMM_SUCCESS, 0)  # answered at the old rate
    assert ph.ping(port, 2)[1] == COMM_RX_TIMEOUT
    assert ph.ping(port, 1)[1] == COMM_SUCCESS  # the others still at 1 Mbit/s
    found, _ = ph.broadcastPing(port)
    assert sorted(found) == [1, 3]
    assert port.setBaudRate(57_600)
    found, _ = ph.broadcastPing(port)
    assert found == {2: [1060, 45]}
    assert ph.read1ByteTxRx(port, 2, BAUD_RATE) == (1, COMM_SUCCESS, 0)


# --- factory reset -------------------------------------------------------------------------
def test_broadcast_factory_reset_of_everything_is_not_executed(bus, sdk):
    port, ph = sdk(bus)
    for servo_id in (1, 2, 3):
        assert ph.write1ByteTxRx(port, servo_id, RETURN_DELAY, 0) == (COMM_SUCCESS, 0)
    ph.factoryReset(port, 0xFE, 0xFF)  # would make every servo ID 1: ignored (X-series firmware 42+)
    assert [ph.read1ByteTxRx(port, i, RETURN_DELAY) for i in (1, 2, 3)] == [(0, COMM_SUCCESS, 0)] * 3
    ph.factoryReset(port, 0xFE, 0x02)  # all but ID and Baud Rate: executed, without a reply
    assert [ph.read1ByteTxRx(port, i, RETURN_DELAY) for i in (1, 2, 3)] == [(250, COMM_SUCCESS, 0)] * 3
    ph.factoryReset(port, 0xFE, 0x01)  # all but ID: the servos go back to 57 600 bit/s
    assert ph.ping(port, 1)[1] == COMM_RX_TIMEOUT
    assert port.setBaudRate(57_600)
    assert [ph.ping(port, i)[1:] for i in (1, 2, 3)] == [(COMM_SUCCESS, 0)] * 3


def test_factory_reset_of_one_servo_resets_its_id_and_baud_rate(bus, sdk):
    port, ph = sdk(bus)
    assert ph.factoryReset(port, 3, 0xFF) == (COMM_SUCCESS, 0)
    assert port.setBaudRate(57_600)
    assert ph.ping(port, 1) == (1200, COMM_SUCCESS, 0)  # the XL330 is ID 1 now, at its factory rate
    assert ph.factoryReset(port, 1, 0xFF) == (COMM_SUCCESS, 0)  # torque on would refuse it: it is off


# --- clear ---------------------------------------------------------------------------------
def test_clear_is_refused_only_while_moving(bus, sdk):
    port, ph = sdk(bus)
    assert ph.write1ByteTxRx(port, 1, TORQUE, 1) == (COMM_SUCCESS, 0)
    assert ph.clearMultiTurn(port, 1) == (COMM_SUCCESS, 0)  # torque on, standing still: allowed
    assert ph.write4ByteTxRx(port, 1, GOAL, 3000) == (COMM_SUCCESS, 0)  # inside the joint's range
    assert wait_for(lambda: ph.read1ByteTxRx(port, 1, MOVING)[0] == 1)
    assert ph.clearMultiTurn(port, 1) == (COMM_SUCCESS, RESULT_FAIL)
    assert wait_for(lambda: ph.read1ByteTxRx(port, 1, MOVING)[0] == 0, timeout=10.0)
    assert ph.clearMultiTurn(port, 1) == (COMM_SUCCESS, 0)


def test_clear_brings_present_position_back_into_one_turn(bus, sdk):
    port, ph = sdk(bus)
    assert ph.write4ByteTxRx(port, 1, HOMING_OFFSET, 3 * 4096) == (COMM_SUCCESS, 0)
    before = to_signed32(ph.read4ByteTxRx(port, 1, PRESENT)[0])
    assert before == 2048 + 3 * 4096  # joint at 0: the centre tick, three turns up
    assert ph.clearMultiTurn(port, 1) == (COMM_SUCCESS, 0)
    assert to_signed32(ph.read4ByteTxRx(port, 1, PRESENT)[0]) == 2048
    assert ph.write1ByteTxRx(port, 1, TORQUE, 1) == (COMM_SUCCESS, 0)  # holds where it is: nothing moves
    assert to_signed32(ph.read4ByteTxRx(port, 1, GOAL)[0]) == 2048
    assert abs(bus.backend.read().position[0]) < 1e-3


# --- undefined addresses and values -----------------------------------------------------------
@pytest.mark.parametrize("address", [14, 28, 147, 160, 252, 577])
def test_undefined_addresses_are_an_access_error(bus, sdk, address):
    port, ph = sdk(bus)
    assert ph.read1ByteTxRx(port, 1, address)[1:] == (COMM_SUCCESS, ACCESS)
    assert ph.write1ByteTxRx(port, 1, address, 0) == (COMM_SUCCESS, ACCESS)


def test_a_read_from_a_defined_address_reads_reserved_bytes_as_zero(bus, sdk):
    port, ph = sdk(bus)
    data, result, error = ph.readTxRx(port, 1, TORQUE, 7)  # 64..70: 66 and 67 are reserved
    assert (result, error) == (COMM_SUCCESS, 0) and data == [0, 0, 0, 0, 2, 0, 0]
    assert ph.readTxRx(port, 3, 226, 4)[2] == ACCESS  # runs past the XL330's table (last byte 227)


@pytest.mark.parametrize("servo_id, accepted", [(1, (0, 1, 3, 4, 5, 16)), (2, (1, 3, 4, 16)),
                                                (3, (0, 1, 3, 4, 5, 16))])
def test_operating_mode_takes_only_the_models_modes(bus, sdk, servo_id, accepted):
    port, ph = sdk(bus)
    for mode in range(18):
        expected = 0 if mode in accepted else DATA_RANGE
        assert ph.write1ByteTxRx(port, servo_id, OPERATING_MODE, mode) == (COMM_SUCCESS, expected), mode
    assert ph.read1ByteTxRx(port, servo_id, OPERATING_MODE)[0] == 16  # the last accepted


# --- indirect addressing ---------------------------------------------------------------------
def test_indirect_addresses_have_the_emanuals_factory_values(bus, sdk):
    port, ph = sdk(bus)
    assert [ph.read2ByteTxRx(port, 1, a)[0] for a in (168, 170, 222, 578, 632)] == [224, 225, 251, 634, 661]
    assert [ph.read2ByteTxRx(port, 3, a)[0] for a in (168, 206)] == [208, 227]
    assert ph.read2ByteTxRx(port, 3, 578)[2] == ACCESS  # the XL330 has 20, all in the first bank


def _point(ph, port, servo_id, first, targets):
    for i, target in enumerate(targets):
        assert ph.write2ByteTxRx(port, servo_id, first + 2 * i, target) == (COMM_SUCCESS, 0)


def test_indirect_data_mirrors_its_targets_both_ways(bus, sdk):
    """The e-manual's example 2: Goal Position's four bytes and LED behind Indirect Data 1..5."""
    port, ph = sdk(bus)
    _point(ph, port, 1, INDIRECT_ADDRESS_1, [116, 117, 118, 119, LED, MOVING, 132, 133, 134, 135])
    assert ph.write1ByteTxRx(port, 1, TORQUE, 1) == (COMM_SUCCESS, 0)
    writer = GroupSyncWrite(port, ph, INDIRECT_DATA_1, 5)
    assert writer.addParam(1, list((2500).to_bytes(4, "little")) + [1]) and writer.txPacket() == COMM_SUCCESS
    assert ph.read4ByteTxRx(port, 1, GOAL)[0] == 2500 and ph.read1ByteTxRx(port, 1, LED)[0] == 1
    reader = GroupSyncRead(port, ph, INDIRECT_DATA_1 + 5, 5)
    assert reader.addParam(1)

    def arrived():
        assert reader.txRxPacket() == COMM_SUCCESS
        moving, present = reader.getData(1, INDIRECT_DATA_1 + 5, 1), reader.getData(1, INDIRECT_DATA_1 + 6, 4)
        return not moving and abs(present - 2500) <= 10

    assert wait_for(arrived, timeout=10.0)  # Moving and Present Position, read through Indirect Data 6..10
    assert ph.write2ByteTxRx(port, 1, INDIRECT_ADDRESS_1, 65) == (COMM_SUCCESS, ACCESS)  # locked: torque on
    assert ph.write1ByteTxRx(port, 1, TORQUE, 0) == (COMM_SUCCESS, 0)  # the ideal servo now stays put
    assert reader.txRxPacket() == COMM_SUCCESS
    assert reader.getData(1, INDIRECT_DATA_1 + 6, 4) == ph.read4ByteTxRx(port, 1, PRESENT)[0]


def test_indirect_writes_follow_the_targets_rules(bus, sdk):
    port, ph = sdk(bus)
    _point(ph, port, 1, INDIRECT_ADDRESS_1, [132, 133, 134, 135, 116, 117, 118, 119])
    assert ph.write4ByteTxRx(port, 1, INDIRECT_DATA_1, 100) == (COMM_SUCCESS, ACCESS)  # Present Position: R
    assert ph.write2ByteTxRx(port, 1, INDIRECT_DATA_1 + 4, 100) == (COMM_SUCCESS, DATA_LENGTH)  # half a goal
    assert ph.write4ByteTxRx(port, 1, 48, 3000) == (COMM_SUCCESS, 0)  # Max Position Limit
    assert ph.write4ByteTxRx(port, 1, INDIRECT_DATA_1 + 4, 3500) == (COMM_SUCCESS, DATA_LIMIT)
    assert ph.write2ByteTxRx(port, 1, INDIRECT_ADDRESS_1, 10) == (COMM_SUCCESS, DATA_RANGE)  # EEPROM target
    assert ph.write2ByteTxRx(port, 1, INDIRECT_ADDRESS_1, 662) == (COMM_SUCCESS, DATA_RANGE)
    assert ph.write2ByteTxRx(port, 3, INDIRECT_ADDRESS_1, 228) == (COMM_SUCCESS, DATA_RANGE)  # XL330: 64..227


def test_indirect_addresses_survive_a_reboot_and_not_a_factory_reset(bus, sdk):
    port, ph = sdk(bus)
    _point(ph, port, 3, INDIRECT_ADDRESS_1, [LED])
    assert ph.write1ByteTxRx(port, 3, XL330_INDIRECT_DATA_1, 1) == (COMM_SUCCESS, 0)
    assert ph.read1ByteTxRx(port, 3, LED)[0] == 1
    assert ph.reboot(port, 3) == (COMM_SUCCESS, 0)
    assert ph.read2ByteTxRx(port, 3, INDIRECT_ADDRESS_1)[0] == LED
    assert ph.read1ByteTxRx(port, 3, XL330_INDIRECT_DATA_1)[0] == 0  # LED is RAM: off again
    assert ph.factoryReset(port, 3, 0x02) == (COMM_SUCCESS, 0)
    assert ph.read2ByteTxRx(port, 3, INDIRECT_ADDRESS_1)[0] == XL330_INDIRECT_DATA_1


# --- indirect addressing, as properties of one servo's table ----------------------------------
_MODELS = list(MODELS_BY_NAME.values())


@st.composite
def _indirect_mapping(draw):
    """(servo, register, first Indirect Data address): the register's bytes behind consecutive slots."""
    model = draw(st.sampled_from(_MODELS))
    targets = [r for r in model.registers.values()
               if r.area == "RAM" and not r.name.startswith("Indirect_") and r.name not in DYNAMIC_LIMITS]
    reg = draw(st.sampled_from(targets))
    data = sorted(model.indirect)
    runs = [a for a in data if all(a + i in model.indirect for i in range(reg.size))]
    first = draw(st.sampled_from(runs))
    servo = VirtualServo(model, 1)
    for i in range(reg.size):
        assert servo.write(model.indirect[first + i], (reg.address + i).to_bytes(2, "little")) == 0
    return servo, reg, first


@settings(max_examples=150, deadline=None)
@given(_indirect_mapping(), st.integers(-(1 << 31), (1 << 32) - 1))
def test_indirect_data_is_its_target_under_the_targets_rules(mapping, value):
    servo, reg, first = mapping
    assert servo.read(first, reg.size) == servo.read(reg.address, reg.size)  # reads mirror
    lo, hi = reg.representable
    value = lo + (value - lo) % (hi - lo + 1)  # a value the register's bytes can hold
    before, direct = bytes(servo.table), servo.check_write(reg.address, reg.encode(value))
    error = servo.write(first, reg.encode(value))
    assert error == direct  # the same answer as a direct write: the target's range, access, ...
    if error:
        assert bytes(servo.table) == before  # all or nothing, through the view too
    else:
        assert servo.get(reg.name) == value and servo.read(first, reg.size) == (0, reg.encode(value))
