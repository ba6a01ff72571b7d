"""`DynamixelBackend`: the `Backend` protocol on Dynamixel X-series servos (Protocol 2.0).

Each control cycle is two transactions on the bus: `command` is ONE Sync Write of
Goal_Position to every servo, `read` is ONE Fast Sync Read (or plain Sync Read where a
servo's firmware lacks it, decided once at connect) of the block Present_Current/Load,
Present_Velocity, Present_Position, nothing else. A servo's hardware error shows in that
read's status packets (their alert bit): its Hardware_Error_Status is then read and raised
as a ServoError. Input voltage and temperature are read on request (`poll_status`). Every
X-series model lays these registers out alike, so one block (from the first joint's model)
serves every servo.

Units: positions [rad] through the joint's offset and direction (`armctl.dynamixel.units`),
velocities [rad/s], efforts [N m]: Present_Current [A] times the model's stall torque per
stall current (a linear motor model through the stall point, an estimate), or Present_Load
[fraction of stall torque] times the stall torque on XL430/XC430; NaN where the table has no
stall current. The raw current [A] of the last read is `DynamixelBackend.current`.
"""

from __future__ import annotations

import logging
import math
import time
from typing import NamedTuple

import numpy as np

from armctl.config.arm import ArmSpec, JointSpec
from armctl.errors import HardwareError, InputError
from armctl.hardware.backend import BackendBase, JointState
from armctl.hardware.dynamixel.bus import DynamixelBus, check_latency_timer
from armctl.hardware.dynamixel.servos import ServoInfo, fast_sync_read_usable, identified, rebooted
from armctl.dynamixel.table import COMMON_REGISTERS, MODELS_BY_NAME, ServoModel
from armctl.dynamixel.registers import Block, OperatingMode, Register, decode_hardware_error
from armctl.dynamixel.units import (
    RETURN_DELAY_UNIT,
    VOLTAGE_UNIT,
    radians_to_ticks,
    ticks_to_radians,
)

log = logging.getLogger(__name__)

RETURN_DELAY_LSB_US = RETURN_DELAY_UNIT / 1e-6  # 2 [us] per LSB of Return_Delay_Time
MAX_RETURN_DELAY_US = COMMON_REGISTERS["Return_Delay_Time"].range[1] * RETURN_DELAY_LSB_US  # 508 [us]


class ServoStatus(NamedTuple):
    """The slowly changing state of one servo, as `poll_status` read it."""

    time: float  # [s] backend clock
    voltage: float  # [V] input voltage
    temperature: float  # [deg C]
    hardware_error: tuple[str, ...]  # names of the set Hardware_Error_Status bits


class _Blocks(NamedTuple):
    """What the control cycle reads and writes, laid out by the table (one model's serves all)."""

    present: Block  # Present_Current or _Load, Present_Velocity, Present_Position
    status: Block  # Present_Input_Voltage, Present_Temperature
    errors: Block  # Hardware_Error_Status
    goal: Block  # Goal_Position

    @classmethod
    def of(cls, model: ServoModel) -> _Blocks:
        return cls(model.block(model.effort_register.name, "Present_Position"),
                   model.block("Present_Input_Voltage", "Present_Temperature"),
                   model.block("Hardware_Error_Status"), model.block("Goal_Position"))


PACKET_OVERHEAD = 10  # [bytes] of a Protocol 2.0 instruction packet besides its parameters (header to CRC)
BITS_PER_BYTE = 10  # on the wire: a start bit, 8 data bits, a stop bit


def cycle_bytes(models: list[ServoModel]) -> int:
    """Bytes on the bus in one control cycle of this driver: the Sync Write of Goal_Position,
    the Fast Sync Read request of the present block and its one status packet (8 bytes, then
    per servo its error, id, data and CRC). Byte stuffing and the servos' return delay aside."""
    n, blocks = len(models), [_Blocks.of(model) for model in models]
    write = PACKET_OVERHEAD + 4 + sum(1 + b.goal.size for b in blocks)
    request = PACKET_OVERHEAD + 4 + n
    reply = 8 + sum(4 + b.present.size for b in blocks)
    return write + request + reply


def max_cycle_rate(models: list[ServoModel], baudrate: int) -> float:
    """[Hz] the most control cycles a second the bytes of `cycle_bytes` leave room for at `baudrate`."""
    return baudrate / (BITS_PER_BYTE * cycle_bytes(models))


def _profile(register: Register, value: int) -> int:
    """`value` within 1 (0 would mean no limit) and the top of the Profile register's range."""
    return min(max(value, 1), register.range[1])


def _effort_scale(model: ServoModel) -> float:
    """[N m] per LSB of `model`'s effort register, Present_Current or _Load (NaN where it cannot be told)."""
    if model.current_unit is None:
        return model.load_unit * model.stall_torque
    if model.stall_current > 0:
        return model.current_unit * model.stall_torque / model.stall_current
    return math.nan


class DynamixelBackend(BackendBase):
    """Dynamixel X-series servos of `arm` on serial `port`.

    baudrate: [bit/s], the arm file's bus.baudrate when None. retries: extra attempts for a
    transient communication failure. hold_on_close: keep torque on at close (default: off).
    return_delay_us: Return_Delay_Time written at connect [us], 0..508. write_position_limits:
    write the joint limits into Min/Max_Position_Limit at connect. fast_sync_read: force
    (True/False) or decide from the firmware (None).
    """

    def __init__(self, arm: ArmSpec, port: str, *, baudrate: int | None = None, retries: int = 3,
                 hold_on_close: bool = False, return_delay_us: int = 0,
                 write_position_limits: bool = False, fast_sync_read: bool | None = None):
        super().__init__(arm)
        if not 0 <= return_delay_us <= MAX_RETURN_DELAY_US:
            raise InputError(f"return_delay_us must be in 0..{MAX_RETURN_DELAY_US:g} ({RETURN_DELAY_LSB_US:g} us "
                             f"units), got {return_delay_us}")
        self.hold_on_close = hold_on_close
        self.return_delay_us = return_delay_us
        self.write_position_limits = write_position_limits
        self._fast_choice = fast_sync_read
        self._ids = tuple(j.servo.id for j in arm.joints)
        self._models = tuple(self._model_of(j) for j in arm.joints)
        self._blocks = _Blocks.of(self._models[0])
        self._offsets = np.array([j.servo.offset for j in arm.joints])
        self._directions = np.array([j.servo.direction for j in arm.joints])
        self._velocity_unit = np.array([m.velocity_unit for m in self._models])
        self._effort_scale = np.array([_effort_scale(m) for m in self._models])
        self._current_unit = np.array([m.current_unit or math.nan for m in self._models])
        self._bus = DynamixelBus(port, baudrate or arm.bus.baudrate, retries=retries,
                                 labels={j.servo.id: j.name for j in arm.joints}, models=self._models)
        self.servos: tuple[ServoInfo, ...] = ()
        self.fast_sync_read: bool | None = None
        self.latency_timer_ms: int | None = None
        self.status: dict[str, ServoStatus] = {}
        self.current = np.full(len(self._ids), math.nan)  # [A] of the last read
        self._reachable: list[int] = []
        self._present = self._status = self._errors = self._writer = None  # made by connect

    @property
    def connected(self) -> bool:
        return self._writer is not None and self._bus.is_open

    @property
    def label(self) -> str:
        return f"the servos on {self._bus.port_name}"

    @staticmethod
    def _model_of(joint: JointSpec) -> ServoModel:
        try:
            return MODELS_BY_NAME[joint.servo.model]
        except KeyError:
            raise InputError(f"joint {joint.name}: unknown servo model {joint.servo.model!r}; "
                             f"known: {', '.join(MODELS_BY_NAME)}") from None

    @property
    def stats(self):
        """Bus counters (transactions, retries, failures by SDK result text) for a run summary."""
        return self._bus.stats

    @property
    def bus(self) -> DynamixelBus:
        return self._bus

    # --- lifecycle ----------------------------------------------------------------------
    def _connect(self) -> None:
        """Open the port, verify every servo's model, configure them (torque off where an EEPROM value
        must change; a servo already configured keeps its torque, holding where it is)."""
        try:
            self._bus.open()
            self.latency_timer_ms = check_latency_timer(self._bus.port_name)
            self.servos = tuple(self._identify(j, m) for j, m in zip(self.arm.joints, self._models))
            if self._fast_choice is None:
                self.fast_sync_read = fast_sync_read_usable(self.servos)
            else:
                self.fast_sync_read = self._fast_choice
            if not self.fast_sync_read:
                log.info("plain Sync Read: a servo's firmware lacks Fast Sync Read (%s)",
                         ", ".join(f"id {s.id} v{s.firmware}" for s in self.servos))
            for servo, joint in zip(self.servos, self.arm.joints):
                self._configure(servo, joint)
            bus, blocks = self._bus, self._blocks
            self._present = bus.sync_reader(blocks.present, self._ids, self.fast_sync_read)
            self._status = bus.sync_reader(blocks.status, self._ids, self.fast_sync_read)
            self._errors = bus.sync_reader(blocks.errors, self._ids, self.fast_sync_read)
            self._writer = bus.sync_writer(blocks.goal)
            for servo_id in self._ids:
                self._writer.addParam(servo_id, [0] * blocks.goal.size)
        except BaseException:
            self._close()
            raise

    def _identify(self, joint: JointSpec, expected: ServoModel) -> ServoInfo:
        number = self._bus.ping(joint.servo.id)
        self._reachable.append(joint.servo.id)
        return identified(self._bus, joint, number)

    def _configure(self, servo: ServoInfo, joint: JointSpec) -> None:
        bus, reg, sid = self._bus, servo.model.register, servo.id
        eeprom = {"Drive_Mode": 0,  # normal sense (the arm file mirrors), velocity-based profile
                  "Operating_Mode": OperatingMode.POSITION,
                  "Return_Delay_Time": int(self.return_delay_us // RETURN_DELAY_LSB_US)}
        if self.write_position_limits:
            ticks = sorted(radians_to_ticks(np.array(joint.limits), offset=joint.servo.offset,
                                            direction=joint.servo.direction))
            low, high = (int(np.clip(t, 0, servo.model.resolution - 1)) for t in ticks)
            eeprom.update(Max_Position_Limit=high, Min_Position_Limit=low)
        # EEPROM is locked while torque is on: torque goes off only where a value must change, so an arm
        # left holding (`armctl move`, `run --hold`) is not dropped by the next connect
        changes = {name: value for name, value in eeprom.items() if bus.read(sid, reg(name)) != value}
        if changes:
            bus.torque(sid, False)
        for name, value in changes.items():
            bus.write(sid, reg(name), value)
        limit = bus.read(sid, reg("Velocity_Limit"))
        velocity = math.ceil(joint.max_velocity / servo.model.velocity_unit)
        if velocity > limit:
            log.warning("%s: max_velocity %.3g rad/s is above the servo's Velocity_Limit (%d = %.3g rad/s); "
                        "profile capped", bus.servo(sid), joint.max_velocity, limit, limit * servo.model.velocity_unit)
            velocity = limit
        bus.write(sid, reg("Profile_Velocity"), _profile(reg("Profile_Velocity"), velocity))
        # No acceleration limit in the servo: its velocity-based profile re-plans to rest at every
        # goal, so a plan streamed at speed v would trail it by v^2 / (2 Profile Acceleration)
        # (14 deg at armctl-4's 80 % of 180 deg/s and 720 deg/s^2). The plan keeps max_acceleration;
        # Profile Velocity caps the speed of any goal.
        bus.write(sid, reg("Profile_Acceleration"), 0)
        status = bus.read(sid, reg("Hardware_Error_Status"))
        if status:
            bus.raise_hardware_error(sid, status)

    def _close(self) -> None:
        """Torque off (unless hold_on_close) on every servo that answered, then close the port."""
        if not self._bus.is_open:
            return
        try:
            if not self.hold_on_close:
                try:
                    self._disable([self._ids.index(servo_id) for servo_id in self._reachable])
                except HardwareError as e:
                    log.error("torque off at close not confirmed %s", e)
        finally:
            self._bus.close()
            self._reachable = []
            self._writer = None

    # --- torque -------------------------------------------------------------------------
    def _enable(self, chosen: list[int]) -> None:
        """Torque on, holding the present position."""
        self._bus.sync_read(self._present, "reading present position")
        for i in chosen:
            sid = self._ids[i]
            present = self._blocks.present.decode(self._present.data_dict[sid])["Present_Position"]
            self._bus.write(sid, self._models[i].register("Goal_Position"), present)
            self._bus.torque(sid, True)

    def _disable(self, chosen: list[int]) -> None:
        """Torque off: the joints go limp. Every servo is tried; HardwareError naming those whose
        torque off was not acknowledged (they may still hold)."""
        refused: dict[str, list[str]] = {}  # why -> the servos it happened to
        for i in chosen:
            try:
                self._bus.torque(self._ids[i], False)
            except HardwareError as e:
                why = str(e).split(": ", 1)[-1] if str(e).startswith("torque off") else str(e)
                refused.setdefault(why, []).append(self._bus.servo(self._ids[i]))
        if refused:
            raise HardwareError("; ".join(f"by {', '.join(servos)}: {why}" for why, servos in refused.items()))

    def reboot(self, servo_id: int) -> None:
        """Reboot one servo (clears a hardware error; torque off), wait for it, configure it again."""
        i = self._ids.index(servo_id) if servo_id in self._ids else None
        if i is None:
            raise InputError(f"servo {servo_id} is not in the arm; ids: {', '.join(map(str, self._ids))}")
        rebooted(self._bus, servo_id)
        self._configure(self.servos[i], self.arm.joints[i])

    # --- the control cycle --------------------------------------------------------------
    def _command(self, positions: np.ndarray) -> None:
        """Goal positions (n,) [rad] in one Sync Write."""
        ticks = radians_to_ticks(positions, offset=self._offsets, direction=self._directions)
        writer, goal = self._writer, self._blocks.goal.registers[0]
        for servo_id, tick in zip(self._ids, ticks.tolist()):
            writer.changeParam(servo_id, list(goal.encode(tick)))
        self._bus.transact("sync write of Goal_Position", None, lambda: (None, writer.txPacket(), 0))

    def _read(self) -> JointState:
        """Present position [rad], velocity [rad/s], effort [N m] of every joint, in ONE sync read."""
        self._bus.sync_read(self._present, "reading present state")
        t = self.now()
        data = self._present.data_dict
        raw_effort, raw_velocity, raw_position = self._blocks.present.unpack(
            b"".join(bytes(data[sid]) for sid in self._ids))
        position = ticks_to_radians(raw_position, offset=self._offsets, direction=self._directions)
        velocity = self._directions * raw_velocity * self._velocity_unit
        effort = self._directions * raw_effort * self._effort_scale
        self.current = raw_effort * self._current_unit
        return JointState(t, position, velocity, effort)

    def poll_status(self) -> dict[str, ServoStatus]:
        """Read voltage, temperature and Hardware_Error_Status (two sync reads) into `status`;
        ServoError if a servo has a hardware error."""
        self.require_connected()
        bus, t = self._bus, self.now()
        bus.sync_read(self._status, "reading input voltage and temperature")
        bus.sync_read(self._errors, "reading Hardware_Error_Status")
        errors = {servo.id: self._blocks.errors.decode(self._errors.data_dict[servo.id])["Hardware_Error_Status"]
                  for servo in self.servos}
        for servo in self.servos:
            block = self._blocks.status.decode(self._status.data_dict[servo.id])
            self.status[servo.joint] = ServoStatus(t, block["Present_Input_Voltage"] * VOLTAGE_UNIT,
                                                   float(block["Present_Temperature"]),
                                                   decode_hardware_error(errors[servo.id]))
        for servo_id, error in errors.items():
            if error:
                bus.raise_hardware_error(servo_id, error)
        return self.status

    def now(self) -> float:
        """Monotonic wall time [s]."""
        return time.monotonic()

    def _wait_until(self, t: float) -> None:
        """Sleep until the monotonic clock reaches `t` [s] (returns at once if it has)."""
        delay = t - time.monotonic()
        if delay > 0:
            time.sleep(delay)
