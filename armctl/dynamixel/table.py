"""Dynamixel X-series model table: Protocol 2.0 control-table registers and servo data.

Data, not scattered constants: every model is a `ServoModel` keyed by its Model Number
(register 0). Numbers come from the ROBOTIS e-manual control-table page named in each
model's `manual` field (https://emanual.robotis.com/docs/en/dxl/x/<model>/), as stored
in the e-manual's source (github.com/ROBOTIS-GIT/emanual, docs/en/dxl/x/<model>.md).

Register values are raw control-table units. `low`/`high` are the e-manual's fixed
"Range" column (writing outside it is a Data Range error); ranges that depend on other
registers (Goal Position within the position limits, Goal Velocity within the velocity
limit, ...) are listed in `DYNAMIC_LIMITS` (writing outside them is a Data Limit error).
Indirect Address n / Indirect Data n are registers like the others (`INDIRECT_LAYOUTS`: 20 on
the XL330, 56 in two banks on the X430/X540), and `ServoModel.indirect` maps each Indirect Data
byte to the Indirect Address register that says where it points. The Indirect Address registers
are listed in the e-manual's RAM table but kept in flash: they are locked while torque is on, as
the EEPROM is ("Indirect address would not be accessible when the torque is already enabled",
dynamixel-sdk's indirect_address example), so their area here is "EEPROM". Operating Mode takes
only the modes its model has (`Register.choices`). Backup Ready (147), the XL330's Startup
Configuration (60) and PWM Slope (62), and the XM540 external ports are not modelled. Registers read or
written together are a `Block` (`ServoModel.block`), whose layout comes from the table. The
register type and what some register values mean are in `armctl.dynamixel.registers`, the
size of their LSBs in `armctl.dynamixel.units`, the Baud Rate values in `armctl.dynamixel.baud`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType


from armctl.dynamixel.registers import EEPROM_END, Block, Register
from armctl.dynamixel.units import LOAD_UNIT, RPM, TICKS_PER_TURN, VELOCITY_UNIT

@dataclass(frozen=True)
class ServoModel:
    """One Dynamixel model: its control table and the physical data the e-manual states."""

    number: int  # Model Number register value, e.g. 1020
    name: str  # "XM430-W350"
    registers: Mapping[str, Register]
    resolution: int  # ticks per turn, 4096
    velocity_unit: float  # [rad/s] per LSB of Present/Goal Velocity (0.229 rpm)
    current_unit: float | None  # [A] per LSB of Present_Current; None where the model has Present_Load
    load_unit: float | None  # [fraction of max torque] per LSB of Present_Load (0.1 %), if it has one
    stall_torque: float  # [N m] at the nominal voltage the e-manual states
    max_velocity: float  # [rad/s] no-load speed at that voltage
    mass: float  # [kg]
    fast_sync_read_firmware: int  # lowest firmware version with Fast Sync Read (per e-manual)
    manual: str  # the e-manual page the numbers come from
    nominal_voltage: float = 12.0  # [V] the voltage stall_torque and max_velocity are given at
    stall_current: float = 0.0  # [A] at stall and nominal voltage (e-manual specifications)
    by_address: Mapping[int, Register] = field(init=False, repr=False, compare=False)
    # Indirect Data n's address -> Indirect Address n's address (the register holding its target)
    indirect: Mapping[int, int] = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        regs = MappingProxyType(dict(self.registers))
        object.__setattr__(self, "registers", regs)
        object.__setattr__(self, "by_address", MappingProxyType({r.address: r for r in regs.values()}))
        object.__setattr__(self, "indirect", MappingProxyType({
            reg.address: regs[f"{INDIRECT_ADDRESS}{name[len(INDIRECT_DATA):]}"].address
            for name, reg in regs.items() if name.startswith(INDIRECT_DATA)}))
        if (self.current_unit is None) == (self.load_unit is None):
            raise ValueError(f"model {self.name}: exactly one of current_unit and load_unit must be set")
        present = "Present_Current" if self.current_unit is not None else "Present_Load"
        if present not in regs:
            raise ValueError(f"model {self.name}: a model with {'a current' if self.current_unit else 'a load'} "
                             f"unit must have {present}")

    def __reduce__(self):
        """A model pickles as its Model Number: the table holds one copy of each."""
        return _model_numbered, (self.number,)

    def register(self, name: str) -> Register:
        """The register called `name`; KeyError naming the valid choices otherwise."""
        try:
            return self.registers[name]
        except KeyError:
            raise KeyError(f"{self.name} has no register {name!r}; it has: {', '.join(self.registers)}") from None

    @property
    def effort_register(self) -> Register:
        """Present_Current, or Present_Load on XL430/XC430 (the same address)."""
        return self.registers["Present_Current" if self.current_unit is not None else "Present_Load"]

    def block(self, first: str, last: str | None = None) -> Block:
        """The registers from `first` to `last` (default: `first` alone), with no gap between them."""
        start, end = self.register(first).address, self.register(last or first).address
        return Block(tuple(sorted((r for r in self.registers.values() if start <= r.address <= end),
                                  key=lambda r: r.address)))


# name, address, size, access, default, low, high, signed  -- the X-series layout shared
# by every model below; per-model values are overridden in _MODEL_DATA.
_X_SERIES = (
    ("Model_Number", 0, 2, "R", 0, None, None, False),
    ("Model_Information", 2, 4, "R", 0, None, None, False),
    ("Firmware_Version", 6, 1, "R", 0, None, None, False),
    ("ID", 7, 1, "RW", 1, 0, 252, False),
    ("Baud_Rate", 8, 1, "RW", 1, 0, 7, False),
    ("Return_Delay_Time", 9, 1, "RW", 250, 0, 254, False),  # 2 [us] units
    ("Drive_Mode", 10, 1, "RW", 0, 0, 13, False),  # bit 0 reverse, 2 time-based profile, 3 torque on by goal
    ("Operating_Mode", 11, 1, "RW", 3, 0, 16, False),
    ("Secondary_ID", 12, 1, "RW", 255, 0, 255, False),  # 253..255 disable it
    ("Protocol_Type", 13, 1, "RW", 2, 1, 2, False),
    ("Homing_Offset", 20, 4, "RW", 0, -1_044_479, 1_044_479, True),
    ("Moving_Threshold", 24, 4, "RW", 10, 0, 1023, False),
    ("Temperature_Limit", 31, 1, "RW", 80, 0, 100, False),
    ("Max_Voltage_Limit", 32, 2, "RW", 160, 95, 160, False),
    ("Min_Voltage_Limit", 34, 2, "RW", 95, 95, 160, False),
    ("PWM_Limit", 36, 2, "RW", 885, 0, 885, False),
    ("Current_Limit", 38, 2, "RW", 1193, 0, 1193, False),
    ("Velocity_Limit", 44, 4, "RW", 200, 0, 1023, False),
    ("Max_Position_Limit", 48, 4, "RW", 4095, 0, 4095, False),
    ("Min_Position_Limit", 52, 4, "RW", 0, 0, 4095, False),
    ("Shutdown", 63, 1, "RW", 52, None, None, False),
    ("Torque_Enable", 64, 1, "RW", 0, 0, 1, False),
    ("LED", 65, 1, "RW", 0, 0, 1, False),
    ("Status_Return_Level", 68, 1, "RW", 2, 0, 2, False),
    ("Registered_Instruction", 69, 1, "R", 0, 0, 1, False),
    ("Hardware_Error_Status", 70, 1, "R", 0, None, None, False),
    ("Velocity_I_Gain", 76, 2, "RW", 1920, 0, 16383, False),
    ("Velocity_P_Gain", 78, 2, "RW", 100, 0, 16383, False),
    ("Position_D_Gain", 80, 2, "RW", 0, 0, 16383, False),
    ("Position_I_Gain", 82, 2, "RW", 0, 0, 16383, False),
    ("Position_P_Gain", 84, 2, "RW", 800, 0, 16383, False),
    ("Feedforward_2nd_Gain", 88, 2, "RW", 0, 0, 16383, False),
    ("Feedforward_1st_Gain", 90, 2, "RW", 0, 0, 16383, False),
    ("Bus_Watchdog", 98, 1, "RW", 0, 0, 127, False),  # 20 [ms] units, 0 = off
    ("Goal_PWM", 100, 2, "RW", 0, None, None, True),
    ("Goal_Current", 102, 2, "RW", 0, None, None, True),
    ("Goal_Velocity", 104, 4, "RW", 0, None, None, True),
    ("Profile_Acceleration", 108, 4, "RW", 0, 0, 32767, False),
    ("Profile_Velocity", 112, 4, "RW", 0, 0, 32767, False),
    ("Goal_Position", 116, 4, "RW", 0, -1_048_575, 1_048_575, True),
    ("Realtime_Tick", 120, 2, "R", 0, 0, 32767, False),
    ("Moving", 122, 1, "R", 0, 0, 1, False),
    ("Moving_Status", 123, 1, "R", 0, None, None, False),
    ("Present_PWM", 124, 2, "R", 0, None, None, True),
    ("Present_Current", 126, 2, "R", 0, None, None, True),
    ("Present_Velocity", 128, 4, "R", 0, None, None, True),
    ("Present_Position", 132, 4, "R", 0, None, None, True),
    ("Velocity_Trajectory", 136, 4, "R", 0, None, None, True),
    ("Position_Trajectory", 140, 4, "R", 0, None, None, True),
    ("Present_Input_Voltage", 144, 2, "R", 0, None, None, False),
    ("Present_Temperature", 146, 1, "R", 0, None, None, False),
)

INDIRECT_ADDRESS, INDIRECT_DATA = "Indirect_Address_", "Indirect_Data_"  # + n, from 1


@dataclass(frozen=True)
class IndirectBank:
    """Indirect Address first..first+count-1 at `address` (2 bytes each), then their Indirect Data bytes."""

    first: int  # n of its first Indirect Address
    count: int
    address: int  # of its first Indirect Address; its first Indirect Data follows the last address


# Per model-name prefix: the banks and the highest address an Indirect Address may point at
# (e-manual control tables: XL330 168-206 / 208-227, "64 ~ 227"; X430/X540 168-222 / 224-251
# and 578-632 / 634-661, "64 ~ 661").
INDIRECT_LAYOUTS: Mapping[str, tuple[tuple[IndirectBank, ...], int]] = MappingProxyType({
    "XL330": ((IndirectBank(1, 20, 168),), 227),
    "X430/X540": ((IndirectBank(1, 28, 168), IndirectBank(29, 28, 578)), 661),
})


def _indirect_rows(layout: tuple[tuple[IndirectBank, ...], int]) -> list[tuple]:
    """`_X_SERIES` rows of a model's Indirect Address and Data registers (factory: each points at its data)."""
    banks, last_target = layout
    rows = []
    for bank in banks:
        data = bank.address + 2 * bank.count
        for i in range(bank.count):
            rows.append((f"{INDIRECT_ADDRESS}{bank.first + i}", bank.address + 2 * i, 2, "RW", data + i,
                         EEPROM_END, last_target, False))
            rows.append((f"{INDIRECT_DATA}{bank.first + i}", data + i, 1, "RW", 0, 0, 255, False))
    return rows


# Operating Mode (11) values each model has (e-manual "Operating Mode (11)" of each page)
_MODES_WITH_CURRENT = (0, 1, 3, 4, 5, 16)
_MODES_WITHOUT_CURRENT = (1, 3, 4, 16)  # XL430, XC430: no current sensing

# Writing outside [low, high] of these gives a Data Limit error; a name is another
# register's value, "-NAME" its negation. Goal_Position's limits apply in Position
# Control Mode (Operating_Mode 3) only; in the other modes its fixed range applies.
DYNAMIC_LIMITS: Mapping[str, tuple[str, str]] = MappingProxyType({
    "Goal_Position": ("Min_Position_Limit", "Max_Position_Limit"),
    "Goal_Velocity": ("-Velocity_Limit", "Velocity_Limit"),
    "Goal_Current": ("-Current_Limit", "Current_Limit"),
    "Goal_PWM": ("-PWM_Limit", "PWM_Limit"),
})


# Fast Sync Read (0x8A) and Fast Bulk Read (0x9A): "X430/540 Series (Fw v45 or above),
# X330 (Fw v46 or above)" (e-manual, https://emanual.robotis.com/docs/en/dxl/protocol2/,
# "Fast Sync Read (0x8A)"). Firmware_Version's default is set to this value so an emulated
# servo has every feature the driver may use.
_FAST_SYNC_READ_FIRMWARE = {"XL330": 46}  # model-name prefix -> firmware; X430/X540: 45

_NO_CURRENT = ("Current_Limit", "Goal_Current")  # XL430/XC430: absent, 126 is Present_Load

# Per model: (number, manual slug, overrides {register: default or (default, low, high)},
# current unit [A] or None, stall torque [N m], no-load speed [rev/min], nominal [V], mass [kg],
# stall current [A]).
# Values below are those of the e-manual page of each model (specifications table at the
# recommended voltage, control-table "Default" and "Range" columns).
_GAINS_XL330_M077 = {"Velocity_I_Gain": 400, "Velocity_P_Gain": 40, "Position_I_Gain": 400,
                     "Position_P_Gain": 400}
_XL330_COMMON = {"Baud_Rate": (1, 0, 6), "Protocol_Type": (2, 2, 22), "Temperature_Limit": 70,
                 "Max_Voltage_Limit": (70, 31, 70), "Min_Voltage_Limit": (35, 31, 70),
                 "Current_Limit": (1750, 0, 1750), "Shutdown": 53}
_X540_DRIVE_MODE = {"Drive_Mode": (0, 0, 15)}  # X540 also has bit 1: leader/follower (dual joint)
_MODEL_DATA = {
    "XL330-M077": (1190, "xl330-m077",
                   {**_XL330_COMMON, **_GAINS_XL330_M077, "Velocity_Limit": (1620, 0, 2047)},
                   0.001, 0.215, 383, 5.0, 0.018, 1.47),
    "XL330-M288": (1200, "xl330-m288",
                   {**_XL330_COMMON, "Velocity_Limit": (445, 0, 2047), "Velocity_I_Gain": 1600,
                    "Velocity_P_Gain": 180, "Position_P_Gain": 400},
                   0.001, 0.52, 103, 5.0, 0.018, 1.47),
    "XL430-W250": (1060, "xl430-w250",
                   {"Temperature_Limit": 72, "Max_Voltage_Limit": (140, 60, 140),
                    "Min_Voltage_Limit": (60, 60, 140), "Velocity_Limit": 415, "Velocity_I_Gain": 1000,
                    "Position_D_Gain": 4000, "Position_P_Gain": 640},
                   None, 1.4, 57, 11.1, 0.0572, 1.3),
    "XC430-W150": (1070, "xc430-w150",
                   {"Max_Voltage_Limit": (160, 60, 160),
                    "Min_Voltage_Limit": (60, 60, 160), "Velocity_Limit": 460, "Position_P_Gain": 460},
                   None, 1.6, 106, 12.0, 0.065, 1.4),
    "XM430-W210": (1030, "xm430-w210", {"Velocity_Limit": 330}, 0.00269, 3.0, 77, 12.0, 0.082, 2.3),
    "XM430-W350": (1020, "xm430-w350", {"Velocity_Limit": 200},
                   0.00269, 4.1, 46, 12.0, 0.082, 2.3),
    "XM540-W150": (1130, "xm540-w150", {**_X540_DRIVE_MODE, "Current_Limit": (2047, 0, 2047), "Velocity_Limit": 380},
                   0.00269, 7.3, 53, 12.0, 0.165, 4.4),
    "XM540-W270": (1120, "xm540-w270", {**_X540_DRIVE_MODE, "Current_Limit": (2047, 0, 2047), "Velocity_Limit": 128},
                   0.00269, 10.6, 30, 12.0, 0.165, 4.4),
    # XH430-W350 is Model Number 1000 on its e-manual page (1010 is the XH430-W210's).
    "XH430-W350": (1000, "xh430-w350",
                   {"Current_Limit": (648, 0, 648), "Velocity_Limit": 130,
                    "Position_P_Gain": 900},
                   0.00269, 3.4, 30, 12.0, 0.082, 1.3),
}


def _registers(number: int, firmware: int, overrides: Mapping, has_current: bool,
               indirect: tuple[tuple[IndirectBank, ...], int]) -> dict[str, Register]:
    out: dict[str, Register] = {}
    for name, address, size, access, default, low, high, signed in (*_X_SERIES, *_indirect_rows(indirect)):
        if not has_current and name in _NO_CURRENT:
            continue
        if not has_current and name == "Present_Current":
            name, low, high = "Present_Load", -1000, 1000
        change = overrides.get(name)
        if isinstance(change, tuple):
            default, low, high = change
        elif change is not None:
            default = change
        if name == "Model_Number":
            default = number
        elif name == "Firmware_Version":
            default = firmware
        area = "EEPROM" if address < EEPROM_END or name.startswith(INDIRECT_ADDRESS) else "RAM"
        choices = None
        if name == "Operating_Mode":
            choices = _MODES_WITH_CURRENT if has_current else _MODES_WITHOUT_CURRENT
        out[name] = Register(name, address, size, area, access, default, low, high, signed, choices)
    return out


def _build_models() -> dict[int, ServoModel]:
    models = {}
    for name, (number, slug, overrides, current, stall, rpm, volts, mass, amps) in _MODEL_DATA.items():
        firmware = _FAST_SYNC_READ_FIRMWARE.get(name[:5], 45)
        models[number] = ServoModel(
            number=number,
            name=name,
            registers=_registers(number, firmware, overrides, current is not None,
                                 INDIRECT_LAYOUTS["XL330" if name.startswith("XL330") else "X430/X540"]),
            resolution=TICKS_PER_TURN,
            velocity_unit=VELOCITY_UNIT,
            current_unit=current,
            load_unit=None if current is not None else LOAD_UNIT,
            stall_torque=stall,
            max_velocity=rpm * RPM,
            mass=mass,
            fast_sync_read_firmware=firmware,
            manual=f"https://emanual.robotis.com/docs/en/dxl/x/{slug}/",
            nominal_voltage=volts,
            stall_current=amps,
        )
    return models


MODELS_BY_NUMBER: Mapping[int, ServoModel] = MappingProxyType(_build_models())
MODELS_BY_NAME: Mapping[str, ServoModel] = MappingProxyType({m.name: m for m in MODELS_BY_NUMBER.values()})


def _layout(register: Register) -> tuple[int, int, bool]:
    return register.address, register.size, register.signed


def _common_registers() -> dict[str, Register]:
    first, *others = MODELS_BY_NUMBER.values()
    return {name: reg for name, reg in first.registers.items()
            if all(name in m.registers and _layout(m.registers[name]) == _layout(reg) for m in others)}


# The registers every model above has at the same address, size and sign: what a bus can read
# and write before it knows a servo's model (Firmware_Version, Torque_Enable,
# Hardware_Error_Status, ...). Their defaults and ranges may differ: a model's own table has those.
COMMON_REGISTERS: Mapping[str, Register] = MappingProxyType(_common_registers())


def _model_numbered(number: int) -> ServoModel:
    return MODELS_BY_NUMBER[number]


def model_named(name: str) -> ServoModel:
    """The model called `name` (e.g. "XM430-W350"); KeyError listing the known models otherwise."""
    try:
        return MODELS_BY_NAME[name]
    except KeyError:
        raise KeyError(f"unknown Dynamixel model {name!r}; known: {', '.join(MODELS_BY_NAME)}") from None
