"""One emulated servo's control table and the write rules a real one enforces."""

from hypothesis import given, settings
from hypothesis import strategies as st

from armctl.dynamixel.table import MODELS_BY_NAME
from armctl.emulator.servo import VirtualServo


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 150), st.binary(min_size=1, max_size=8), st.booleans())
def test_a_write_is_all_or_nothing(address, data, torque):
    """Whatever is written where: either exactly those bytes change, or none (with an error)."""
    servo = VirtualServo(MODELS_BY_NAME["XM430-W350"], 1)
    servo.set("Torque_Enable", int(torque))
    before = bytes(servo.table)
    error = servo.write(address, data)
    after = bytes(servo.table)
    if error:
        assert after == before
    else:
        assert after[address: address + len(data)] == data
        assert after[:address] == before[:address] and after[address + len(data):] == before[address + len(data):]
        assert not (torque and address < 64)  # EEPROM stays locked with torque on
