"""The control table of one emulated Dynamixel servo and the rules a real one enforces.

A `VirtualServo` holds the raw bytes of its model's control table and answers reads and
writes with the Protocol 2.0 error a real X-series servo gives: Access error for a read that
starts at an undefined address or runs past the table, a write to read-only registers or
undefined addresses, and EEPROM while torque is on; Data Range error outside a register's
fixed range or list of values (Operating Mode); Data Limit error outside a limit set by
another register (Goal Position within the position limits in Position Control Mode, Goal
Velocity within the Velocity Limit, ...); Data Length error for a write covering part of a
register. A write is all or nothing. Undefined bytes inside a read read 0.

Indirect Data bytes are views: each reads and writes the byte its Indirect Address points at,
under that byte's register's rules (a write through them to a read-only register is an Access
error, a partial one a Data Length error, ...). A pointer at another Indirect Data byte or at
an undefined address is not followed: the byte reads 0 and refuses writes (Access error).

Motion: a Goal Position written with torque on starts a profile (`armctl.emulator.profile`,
from Drive Mode, Profile Velocity and Acceleration, re-planned from the present setpoint and its
speed); the bus asks for the setpoint each instant (`setpoint`) and feeds the joint's state back
(`set_present`), which also fills Moving, Moving Status, Position/Velocity Trajectory and
Present Current or Load (the motor's torque through the model's torque constant). The Bus
Watchdog's expiry (`expire_watchdog`) stops the servo and locks the Goal registers.
"""

from __future__ import annotations

import logging
import math

from armctl.dynamixel.baud import BAUD_RATE_VALUES
from armctl.dynamixel.codec import ALERT, ErrorCode
from armctl.dynamixel.table import DYNAMIC_LIMITS, ServoModel
from armctl.dynamixel.registers import OperatingMode, Register
from armctl.dynamixel.units import (
    REALTIME_TICK_UNIT,
    RETURN_DELAY_UNIT,
    VOLTAGE_UNIT,
    radians_to_ticks,
)
from armctl.emulator.profile import TICKS_PER_RAD, at_rest, plan

log = logging.getLogger(__name__)

ROOM_TEMPERATURE = 25  # [deg C] reported by Present_Temperature
# Moving Status windows (the e-manual names them, gives no value): the servo is in position within
# IN_POSITION of the profile's goal once the profile is done, and not following (bit 3) when
# Present Position is more than FOLLOWING_ERROR from Position Trajectory.
IN_POSITION = 20  # [ticks] 1.8 deg
FOLLOWING_ERROR = 100  # [ticks] 8.8 deg
IN_POSITION_BIT, PROFILE_ONGOING_BIT, FOLLOWING_ERROR_BIT = 0x01, 0x02, 0x08
WATCHDOG_UNIT = 0.02  # [s] per LSB of Bus Watchdog
WATCHDOG_EXPIRED = 0xFF  # Bus Watchdog reads -1 (0xFF) once it expired
TORQUE_ON_BY_GOAL = 0b1000  # Drive Mode bit 3
POSITION_MODES = (OperatingMode.POSITION, OperatingMode.EXTENDED_POSITION, OperatingMode.CURRENT_BASED_POSITION)
GOALS = ("Goal_PWM", "Goal_Current", "Goal_Velocity", "Goal_Position")
# Factory Reset (0x06) option -> the registers it keeps
_FACTORY_RESET_KEEPS = {0xFF: (), 0x01: ("ID",), 0x02: ("ID", "Baud_Rate")}


class VirtualServo:
    """One servo's control table. Angles [rad] are joint angles (offset/direction applied)."""

    def __init__(self, model: ServoModel, servo_id: int, *, offset: float = 0.0, direction: int = 1,
                 firmware: int | None = None):
        self.model = model
        self.offset = offset
        self.direction = direction
        self._size = max(r.address + r.size for r in model.registers.values())
        self._owner: list[Register | None] = [None] * self._size
        for reg in model.registers.values():
            for a in range(reg.address, reg.address + reg.size):
                self._owner[a] = reg
        # name -> (start, end, signed, lowest, highest): get/set run on every poll of the bus
        self._slots = {r.name: (r.address, r.address + r.size, r.signed, *r.representable)
                       for r in model.registers.values()}
        self._indirect = bytearray(self._size)  # 1 where the byte is an Indirect Data view
        for a in model.indirect:
            self._indirect[a] = 1
        self._eeprom = tuple(r.name for r in model.registers.values() if r.area == "EEPROM")
        self.table = bytearray(self._size)
        self.registered: tuple[int, bytes] | None = None  # pending Reg Write
        self.profile = at_rest(0.0, 0.0)  # the setpoint's motion [ticks, bus time]
        self.goal_written = False  # a Goal Position arrived that no profile follows yet
        self._factory(keep=())
        self.set("ID", servo_id)
        if firmware is not None:
            self.set("Firmware_Version", firmware)
        self.torque_changed = None  # callback(servo, on: bool), set by the bus

    # --- raw access -------------------------------------------------------------------
    def raw(self, name: str) -> bytes:
        """The register's bytes as stored (little-endian)."""
        start, end, _, _, _ = self._slot(name)
        return bytes(self.table[start:end])

    def get(self, name: str) -> int:
        start, end, signed, _, _ = self._slot(name)
        return int.from_bytes(self.table[start:end], "little", signed=signed)

    def set(self, name: str, value: int) -> None:
        """Store a value without the write rules (the servo's own updates), clamped to what it can hold."""
        start, end, signed, lo, hi = self._slot(name)
        self.table[start:end] = min(max(int(value), lo), hi).to_bytes(end - start, "little", signed=signed)

    def _slot(self, name: str) -> tuple[int, int, bool, int, int]:
        """(start, end, signed, lowest, highest) of a register's bytes; KeyError naming the registers."""
        slot = self._slots.get(name)
        if slot is None:
            self.model.register(name)  # raises, listing the model's registers
        return slot

    @property
    def id(self) -> int:
        return self.get("ID")

    @property
    def baudrate(self) -> int:
        """[bit/s] the rate its Baud Rate (8) selects: the only one it hears."""
        return BAUD_RATE_VALUES[self.get("Baud_Rate")]

    @property
    def return_delay(self) -> float:
        """Return Delay Time [s]."""
        return self.get("Return_Delay_Time") * RETURN_DELAY_UNIT

    @property
    def status_return_level(self) -> int:
        return self.get("Status_Return_Level")

    @property
    def torque_on(self) -> bool:
        return bool(self.get("Torque_Enable"))

    @property
    def fast_read(self) -> bool:
        """Whether this servo's firmware knows Fast Sync/Bulk Read (0x8A, 0x9A)."""
        return self.get("Firmware_Version") >= self.model.fast_sync_read_firmware

    @property
    def alert(self) -> int:
        """ERR bit 7 for status packets: set while Hardware Error Status is non-zero."""
        return ALERT if self.get("Hardware_Error_Status") else 0

    # --- instructions -----------------------------------------------------------------
    def read(self, address: int, length: int) -> tuple[int, bytes]:
        """(error, data) for a Read of `length` bytes from `address`."""
        if length < 1 or address < 0 or address + length > self._size or self._owner[address] is None:
            return ErrorCode.ACCESS, b""
        if not any(self._indirect[address: address + length]):
            return ErrorCode.NONE, bytes(self.table[address: address + length])
        table, indirect = self.table, self._indirect
        return ErrorCode.NONE, bytes(table[a] if not indirect[a] else 0 if (p := self._target(a)) is None else table[p]
                                     for a in range(address, address + length))

    def check_write(self, address: int, data: bytes) -> int:
        """The error a Write of `data` at `address` would give (0: it would succeed)."""
        error, _ = self._checked(address, data)
        return error

    def write(self, address: int, data: bytes) -> int:
        """Apply a Write if the rules allow it; return its error (0: written)."""
        error, writes = self._checked(address, data)
        if error:
            return error
        was_on = self.torque_on
        for p, byte in writes.items():
            self.table[p] = byte
        new_goal = self.model.register("Goal_Position").address in writes  # directly or through Indirect Data
        by_goal = new_goal and not was_on and self.get("Drive_Mode") & TORQUE_ON_BY_GOAL
        if by_goal and not self.get("Hardware_Error_Status") & self.get("Shutdown"):
            self.set("Torque_Enable", 1)  # Drive Mode bit 3: a goal turns the torque on and is then followed
        written = self.get("Goal_Position")
        if self.torque_on != was_on:
            if self.torque_on:  # torque on holds the present position (Backend protocol)
                self.set("Goal_Position", self.get("Present_Position"))
            self._notify_torque()
        if new_goal:
            self.set("Goal_Position", written)
            self.goal_written = True
        return ErrorCode.NONE

    def reg_write(self, address: int, data: bytes) -> int:
        error = self.check_write(address, data)
        if not error:
            self.registered = (address, bytes(data))
            self.set("Registered_Instruction", 1)
        return error

    def action(self) -> int:
        if self.registered is None:
            return ErrorCode.INSTRUCTION  # Action without Reg Write
        address, data = self.registered
        self.registered = None
        self.set("Registered_Instruction", 0)
        return self.write(address, data)

    def reboot(self) -> None:
        """RAM back to its defaults; EEPROM (ID, Firmware Version, Indirect Addresses) kept; errors cleared."""
        was_on = self.torque_on
        self._factory(keep=self._eeprom)
        self.registered = None
        if was_on:
            self._notify_torque()

    def clear_multi_turn(self) -> int:
        """Clear (0x10) of the turn count: Present Position back into one turn (0..resolution-1).

        Refused with Result Fail while Moving (122) is 1 (e-manual, Protocol 2.0 "Clear"). The
        joint does not move: the servo's tick origin shifts by whole turns, Goal Position, Position
        Trajectory and the (finished) profile with it.
        """
        if self.get("Moving"):
            return ErrorCode.RESULT_FAIL
        resolution = self.model.resolution
        turns = self.get("Present_Position") // resolution
        if turns:
            shift = turns * resolution
            self.offset -= turns * 2 * math.pi
            for name in ("Present_Position", "Goal_Position", "Position_Trajectory"):
                self.set(name, self.get(name) - shift)
            self.profile = self.profile._replace(
                pieces=tuple(p._replace(position=p.position - shift) for p in self.profile.pieces))
        return ErrorCode.NONE

    def check_factory_reset(self, option: int) -> int:
        """The error a Factory Reset with `option` would give: Data Range for an unknown option,
        Access while torque is on (0: it would run)."""
        if option not in _FACTORY_RESET_KEEPS:
            return ErrorCode.DATA_RANGE
        return ErrorCode.ACCESS if self.torque_on else ErrorCode.NONE

    def factory_reset(self, option: int) -> int:
        """Factory Reset: 0xFF everything, 0x01 all but ID, 0x02 all but ID and Baud Rate."""
        error = self.check_factory_reset(option)
        if not error:
            self._factory(keep=(*_FACTORY_RESET_KEEPS[option], "Firmware_Version"))
        return error

    # --- state from and to the motion model -------------------------------------------
    def raise_hardware_error(self, bit: int) -> None:
        """Set a Hardware Error Status bit; torque goes off if Shutdown has that bit."""
        self.set("Hardware_Error_Status", self.get("Hardware_Error_Status") | 1 << bit)
        if self.get("Shutdown") >> bit & 1 and self.torque_on:
            self.set("Torque_Enable", 0)
            self._notify_torque()
        log.info("servo %d: hardware error bit %d raised (status 0x%02x)", self.id, bit,
                 self.get("Hardware_Error_Status"))

    @property
    def watchdog_expired(self) -> bool:
        return self.get("Bus_Watchdog") == WATCHDOG_EXPIRED

    def watchdog_due(self, silent: float) -> bool:
        """Whether the Bus Watchdog expires after `silent` [s] without an instruction (torque on only)."""
        limit = self.get("Bus_Watchdog")
        return self.torque_on and 0 < limit < WATCHDOG_EXPIRED and silent > limit * WATCHDOG_UNIT

    def expire_watchdog(self, t: float) -> None:
        """The Bus Watchdog expired at bus time `t` [s]: stop where it is with a zero profile, torque kept."""
        self.set("Profile_Velocity", 0)
        self.set("Profile_Acceleration", 0)
        self.hold(t)
        self.set("Bus_Watchdog", WATCHDOG_EXPIRED)
        log.info("servo %d: bus watchdog expired at %.3f s", self.id, t)

    def hold(self, t: float) -> None:
        """From bus time `t` [s] the setpoint stays at Present Position (torque on, a stop)."""
        self.profile = at_rest(t, self.get("Present_Position"))
        self.goal_written = False

    def start_profile(self, t: float) -> None:
        """A Goal Position was written by bus time `t` [s]: plan its profile from the setpoint's present state.

        Only the position modes follow Goal Position; in the others (not modelled) the servo holds.
        """
        self.goal_written = False
        if self.get("Operating_Mode") not in POSITION_MODES:
            return
        position, velocity = self.profile.state(t)
        self.profile = plan(t, position, velocity, self.get("Goal_Position"), drive_mode=self.get("Drive_Mode"),
                            profile_velocity=self.get("Profile_Velocity"),
                            profile_acceleration=self.get("Profile_Acceleration"))

    def setpoint(self, t: float) -> float:
        """The profile's setpoint at bus time `t` [s] in ticks of the servo's own sense (Homing Offset removed).

        `ticks_to_radians` with the servo's offset and direction makes it a joint angle.
        """
        return self.profile.state(t)[0] - self.get("Homing_Offset")

    def set_present(self, position: float, velocity: float, effort: float, time: float) -> None:
        """Present registers from the joint's state: [rad], [rad/s], motor torque [N m], bus time [s].

        Present Current is the motor's torque through the model's torque constant (stall torque /
        stall current); models without current sensing give Present Load (0.1 % of the stall torque).
        """
        model = self.model
        ticks = radians_to_ticks(position, offset=self.offset, direction=self.direction,
                                 resolution=model.resolution)
        present = ticks + self.get("Homing_Offset")
        self.set("Present_Position", present)
        raw_velocity = round(self.direction * velocity / model.velocity_unit)
        self.set("Present_Velocity", raw_velocity)
        if not math.isfinite(effort):
            effort = 0.0
        servo_effort = self.direction * effort
        if model.current_unit is not None:
            amps = servo_effort / model.stall_torque * model.stall_current
            self.set("Present_Current", round(amps / model.current_unit))
        else:
            self.set("Present_Load", round(servo_effort / model.stall_torque / model.load_unit))
        ticks_per_wrap = model.register("Realtime_Tick").range[1] + 1
        self.set("Realtime_Tick", int(time * (1 / REALTIME_TICK_UNIT)) % ticks_per_wrap)
        self.set("Present_Input_Voltage", round(model.nominal_voltage / VOLTAGE_UNIT))
        self.set("Present_Temperature", ROOM_TEMPERATURE)
        self._set_motion(present, raw_velocity, time)

    def refresh_motion(self, time: float) -> None:
        """Moving, Moving Status and the trajectory registers at bus time `time` [s], from the
        present registers of the last update (a profile just started shows at once)."""
        self._set_motion(self.get("Present_Position"), self.get("Present_Velocity"), time)

    def _set_motion(self, present: int, raw_velocity: int, time: float) -> None:
        """Position/Velocity Trajectory, Moving Status and Moving at bus time `time` [s]."""
        if not self.torque_on:
            self.profile = at_rest(time, present)  # no profile without torque: the setpoint is where it is
        setpoint, speed = self.profile.state(time)
        self.set("Position_Trajectory", round(setpoint))
        self.set("Velocity_Trajectory", round(speed / (self.model.velocity_unit * TICKS_PER_RAD)))
        status = 0
        if self.torque_on:
            ongoing = self.profile.ongoing(time)
            status = self.profile.kind << 4
            status |= PROFILE_ONGOING_BIT if ongoing else 0
            status |= IN_POSITION_BIT if not ongoing and abs(self.profile.goal - present) <= IN_POSITION else 0
            status |= FOLLOWING_ERROR_BIT if abs(setpoint - present) > FOLLOWING_ERROR else 0
        self.set("Moving_Status", status)
        arriving = self.torque_on and not status & IN_POSITION_BIT
        self.set("Moving", abs(raw_velocity) > self.get("Moving_Threshold") or arriving)

    # --- internals --------------------------------------------------------------------
    def _target(self, address: int) -> int | None:
        """The byte an Indirect Data byte at `address` stands for; None if its pointer is not followed."""
        pointer = self.model.indirect[address]
        target = self.table[pointer] | self.table[pointer + 1] << 8
        if target >= self._size or self._owner[target] is None or self._indirect[target]:
            return None
        return target

    def _checked(self, address: int, data: bytes) -> tuple[int, dict[int, int]]:
        """(error, {table address: byte}) of a Write of `data` at `address`, Indirect Data resolved."""
        if not data or address < 0 or address + len(data) > self._size:
            return ErrorCode.ACCESS, {}
        writes: dict[int, int] = {}
        for a, byte in zip(range(address, address + len(data)), data):
            p = self._target(a) if self._indirect[a] else a
            if p is None or self._owner[p] is None:
                return ErrorCode.ACCESS, {}
            writes[p] = byte
        values: dict[str, int] = {}
        for p in writes:
            reg = self._owner[p]
            if reg.name in values:
                continue
            if any(a not in writes for a in range(reg.address, reg.address + reg.size)):
                return ErrorCode.DATA_LENGTH, {}
            values[reg.name] = reg.decode(bytes(writes[a] for a in range(reg.address, reg.address + reg.size)))
        for name, value in values.items():
            reg = self.model.registers[name]
            if reg.access != "RW" or (reg.area == "EEPROM" and self.torque_on):
                return ErrorCode.ACCESS, {}
            if name in GOALS and self.watchdog_expired:
                return ErrorCode.DATA_RANGE, {}  # Goal registers are locked until Bus Watchdog is written 0
            if not reg.accepts(value):
                return ErrorCode.DATA_RANGE, {}
        for name, value in values.items():
            limits = self._dynamic_limits(name)
            if limits is not None and not limits[0] <= value <= limits[1]:
                return ErrorCode.DATA_LIMIT, {}
        if values.get("Torque_Enable") == 1 and self.get("Hardware_Error_Status") & self.get("Shutdown"):
            return ErrorCode.RESULT_FAIL, {}  # a shutdown error keeps torque off until reboot
        return ErrorCode.NONE, writes

    def _dynamic_limits(self, name: str) -> tuple[int, int] | None:
        bounds = DYNAMIC_LIMITS.get(name)
        if bounds is None or bounds[0].lstrip("-") not in self.model.registers:
            return None
        if name == "Goal_Position" and self.get("Operating_Mode") != OperatingMode.POSITION:
            return None
        return tuple(-self.get(b[1:]) if b.startswith("-") else self.get(b) for b in bounds)

    def _factory(self, keep: tuple[str, ...]) -> None:
        kept = {name: self.get(name) for name in keep}
        for reg in self.model.registers.values():
            self.table[reg.address: reg.address + reg.size] = reg.encode(reg.default)
        for name, value in kept.items():
            self.set(name, value)

    def _notify_torque(self) -> None:
        if self.torque_changed is not None:
            self.torque_changed(self, self.torque_on)
