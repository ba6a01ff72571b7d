"""Register blocks, shared registers and register values against the X-series e-manual pages.

Addresses and values are written out here from the e-manual (https://emanual.robotis.com/
docs/en/dxl/x/xm430-w350/, "Control Table", "Operating Mode (11)", "Status Return Level (68)",
"Hardware Error Status (70)"), independently of the table's own data.
"""

import math
import re
from pathlib import Path

import numpy as np
import pytest

from armctl.dynamixel import units
from armctl.dynamixel.table import COMMON_REGISTERS, MODELS_BY_NAME
from armctl.dynamixel.registers import HARDWARE_ERROR_BITS, Block, HardwareErrorBit, OperatingMode, StatusReturnLevel, decode_hardware_error

XM, XL = MODELS_BY_NAME["XM430-W350"], MODELS_BY_NAME["XL430-W250"]


@pytest.mark.parametrize("model", [XM, XL], ids=lambda m: m.name)
def test_the_present_block_is_126_to_135_on_every_layout(model):
    block = model.block(model.effort_register.name, "Present_Position")
    assert (block.address, block.size) == (126, 10)
    assert [r.name for r in block.registers] == [model.effort_register.name, "Present_Velocity", "Present_Position"]
    assert block.dtype == np.dtype([(model.effort_register.name, "<i2"), ("Present_Velocity", "<i4"),
                                    ("Present_Position", "<i4")])


def test_blocks_decode_one_servo_and_unpack_many():
    present = XM.block("Present_Current", "Present_Position")
    one = bytes.fromhex("FBFF FDFFFFFF 00080000")  # -5, -3, 2048, little-endian two's complement
    two = bytes.fromhex("0700 0C000000 FFFFFFFF")  # 7, 12, -1
    assert present.decode(one) == {"Present_Current": -5, "Present_Velocity": -3, "Present_Position": 2048}
    assert present.decode(list(two))["Present_Position"] == -1  # dynamixel-sdk's lists too
    effort, velocity, position = present.unpack(one + two)
    assert effort.tolist() == [-5, 7] and velocity.tolist() == [-3, 12] and position.tolist() == [2048, -1]
    status = XM.block("Present_Input_Voltage", "Present_Temperature")
    assert (status.address, status.size) == (144, 3)
    assert status.decode(bytes([120, 0, 25])) == {"Present_Input_Voltage": 120, "Present_Temperature": 25}
    assert (XM.block("Goal_Position").address, XM.block("Goal_Position").size) == (116, 4)


def test_a_block_has_no_gaps():
    with pytest.raises(ValueError, match=r"^block: Velocity_I_Gain \(address 76\) does not follow "
                                         r"Hardware_Error_Status \(address 70, size 1\)$"):
        XM.block("Hardware_Error_Status", "Velocity_I_Gain")
    with pytest.raises(ValueError, match="does not follow"):
        Block((XM.register("Goal_Position"), XM.register("Present_Position")))


def test_common_registers_are_where_every_model_has_them():
    assert {name: (r.address, r.size) for name, r in COMMON_REGISTERS.items()
            if name in ("Firmware_Version", "Torque_Enable", "Hardware_Error_Status", "Goal_Position")} == {
        "Firmware_Version": (6, 1), "Torque_Enable": (64, 1), "Hardware_Error_Status": (70, 1),
        "Goal_Position": (116, 4)}
    assert "Present_Current" not in COMMON_REGISTERS and "Present_Load" not in COMMON_REGISTERS  # XL430 vs XM430


def test_register_values_are_the_emanuals():
    assert {m.name: m.value for m in OperatingMode} == {
        "CURRENT": 0, "VELOCITY": 1, "POSITION": 3, "EXTENDED_POSITION": 4, "CURRENT_BASED_POSITION": 5, "PWM": 16}
    assert [int(level) for level in StatusReturnLevel] == [0, 1, 2]
    assert dict(HARDWARE_ERROR_BITS) == {0: "input voltage", 2: "overheating", 3: "motor encoder",
                                         4: "electrical shock", 5: "overload"}
    assert HardwareErrorBit.OVERLOAD == 5 and decode_hardware_error(0b100001) == ("input voltage", "overload")
    assert XM.register("Shutdown").default == 0b110100  # overheating, electrical shock, overload


def test_units_are_the_emanuals():
    assert units.VELOCITY_UNIT == pytest.approx(0.229 * 2 * math.pi / 60)  # 0.229 rev/min
    assert units.PROFILE_ACCELERATION_UNIT == pytest.approx(214.577 * 2 * math.pi / 3600)  # 214.577 rev/min^2
    assert (units.VOLTAGE_UNIT, units.RETURN_DELAY_UNIT, units.REALTIME_TICK_UNIT, units.LOAD_UNIT) == (
        0.1, 2e-6, 1e-3, 0.001)
    assert all(m.resolution == units.TICKS_PER_TURN == 4096 for m in MODELS_BY_NAME.values())


def test_model_table_against_the_emanual():
    """Model numbers and units as the e-manual control-table pages give them."""
    numbers = {m.name: m.number for m in MODELS_BY_NAME.values()}
    assert numbers == {"XL330-M077": 1190, "XL330-M288": 1200, "XL430-W250": 1060, "XC430-W150": 1070,
                       "XM430-W210": 1030, "XM430-W350": 1020, "XM540-W150": 1130, "XM540-W270": 1120,
                       "XH430-W350": 1000}
    xm, xl = MODELS_BY_NAME["XM430-W350"], MODELS_BY_NAME["XL430-W250"]
    assert xm.velocity_unit == pytest.approx(0.229 * 2 * np.pi / 60)
    assert xm.current_unit == 0.00269 and xl.current_unit is None and xl.load_unit == 0.001
    assert xm.effort_register.name == "Present_Current" and xl.effort_register.name == "Present_Load"
    assert "Goal_Current" not in xl.registers and "Current_Limit" not in xl.registers
    assert xm.max_velocity == pytest.approx(46 * 2 * np.pi / 60)  # 46 rev/min at 12 V
    for model in MODELS_BY_NAME.values():
        regs = sorted(model.registers.values(), key=lambda r: r.address)
        assert all(a.address + a.size <= b.address for a, b in zip(regs, regs[1:]))  # no overlaps
        # EEPROM: below 64, and the Indirect Addresses (kept in flash, locked while torque is on)
        assert all((r.area == "EEPROM") == (r.address < 64 or r.name.startswith("Indirect_Address_")) for r in regs)
        assert model.manual == f"https://emanual.robotis.com/docs/en/dxl/x/{model.name.lower()}/"
    with pytest.raises(KeyError, match=r"XM430-W350 has no register 'Goal_Torque'; it has: Model_Number"):
        xm.register("Goal_Torque")


def test_register_encoding_is_little_endian_twos_complement():
    reg = MODELS_BY_NAME["XM430-W350"].register("Goal_Velocity")
    assert reg.encode(-2) == b"\xfe\xff\xff\xff" and reg.decode(b"\xfe\xff\xff\xff") == -2
    assert reg.range == (-(1 << 31), (1 << 31) - 1)


def test_the_arm_file_docs_give_every_models_ratings_as_the_table_has_them():
    docs = (Path(__file__).resolve().parents[2] / "docs" / "arm-files.md").read_text()
    section = docs.split("## Servo models")[1].split("\n## ")[0]
    rows = {cells[0]: cells[1:] for cells in (
        [c.strip() for c in line.strip("|").split("|")] for line in section.splitlines()
        if re.match(r"\| X", line))}
    assert set(rows) == set(MODELS_BY_NAME)
    for name, model in MODELS_BY_NAME.items():
        volts, rpm, degrees, stall, amps, grams = map(float, rows[name])
        assert (volts, rpm, stall, amps, grams) == (model.nominal_voltage, pytest.approx(model.max_velocity / units.RPM),
                                                   model.stall_torque, model.stall_current,
                                                   pytest.approx(model.mass * 1000)), name
        assert degrees == round(math.degrees(model.max_velocity)), name
