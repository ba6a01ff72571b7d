"""An arm's servos on a bus as they are: identified, read, switched, rebooted, never configured.

What `armctl read`, `torque` and `reboot` do to a live arm that may be holding a pose:
unlike `DynamixelBackend.connect` nothing is written at open (no torque off, no mode, no
profile), so reading an arm never drops it. `ArmServos` maps the arm file's joints onto a
`DynamixelBus`; `identified` is the model check both share.

`read()` is ONE (Fast) Sync Read per sample of the contiguous block Present_PWM (124) ..
Present_Temperature (146), decoded per model (`armctl.dynamixel.table`): Present_Current [A]
through the model's current unit, or Present_Load [fraction of the maximum torque] on XL430 and
XC430, which sense no current. Hardware_Error_Status (70) is read only for a servo whose status
packet carries the alert bit.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Sequence
from typing import NamedTuple

from armctl.config.arm import ArmSpec, JointSpec
from armctl.dynamixel.codec import is_alert
from armctl.dynamixel.registers import Block, decode_hardware_error
from armctl.dynamixel.table import MODELS_BY_NAME, MODELS_BY_NUMBER, ServoModel
from armctl.dynamixel.units import VOLTAGE_UNIT, ticks_to_radians
from armctl.errors import HardwareError, InputError
from armctl.hardware.dynamixel.bus import TORQUE_ENABLE, DynamixelBus

REBOOT_TIMEOUT = 2.0  # [s] for a rebooted servo to answer again
STATE_FIRST, STATE_LAST = "Present_PWM", "Present_Temperature"  # the block one state read covers


class ServoInfo(NamedTuple):
    """A servo as it answered on the bus."""

    id: int
    joint: str
    model: ServoModel
    firmware: int


class ServoReading(NamedTuple):
    """One servo's state from one read, in joint units (its offset and direction applied)."""

    position: float  # [rad] joint angle
    velocity: float  # [rad/s]
    current: float | None  # [A]; None on models without current sensing (XL430, XC430)
    load: float | None  # [fraction of the maximum torque] on those models; None elsewhere
    temperature: float | None  # [deg C]; None where unknown (simulation)
    voltage: float | None  # [V] input voltage; None where unknown
    errors: tuple[str, ...] = ()  # names of the set Hardware_Error_Status bits


def model_of(joint: JointSpec) -> ServoModel:
    """The table's model of a joint's servo."""
    return MODELS_BY_NAME[joint.servo.model]


def readings_of(arm: ArmSpec, state, status=None) -> dict[str, ServoReading]:
    """Joint -> ServoReading of a backend's `JointState` (position [rad], velocity [rad/s], effort
    [N m]): the current [A] or load from the effort through each servo's model (stall torque and
    current); temperature, voltage and hardware errors from `status` (joint -> the DynamixelBackend's
    `ServoStatus`) where it has the joint, else None (a simulation)."""
    readings = {}
    for i, joint in enumerate(arm.joints):
        model, torque = model_of(joint), float(state.effort[i])
        current = torque * model.stall_current / model.stall_torque if model.current_unit is not None else None
        load = torque / model.stall_torque if model.load_unit is not None else None
        polled = (status or {}).get(joint.name)
        readings[joint.name] = ServoReading(
            float(state.position[i]), float(state.velocity[i]), current, load,
            polled.temperature if polled else None, polled.voltage if polled else None,
            tuple(polled.hardware_error) if polled else ())
    return readings


def identified(bus: DynamixelBus, joint: JointSpec, number: int) -> ServoInfo:
    """The servo of `joint` that answered a ping with Model Number `number`; HardwareError naming the
    fix if that is not the arm file's model."""
    expected, servo_id = model_of(joint), joint.servo.id
    if number != expected.number:
        found = MODELS_BY_NUMBER.get(number)
        reported = f"{found.name} (model {number})" if found else f"model {number}, unknown to armctl"
        raise HardwareError(f"servo {servo_id}: arm file says {expected.name}, bus reports {reported}; "
                            f"fix joint {joint.name}'s servo model or id in the arm file")
    return ServoInfo(servo_id, joint.name, expected, bus.firmware(servo_id))


def fast_sync_read_usable(servos: Iterable[ServoInfo]) -> bool:
    """Whether every servo's firmware has Fast Sync Read."""
    return all(s.firmware >= s.model.fast_sync_read_firmware for s in servos)


def rebooted(bus: DynamixelBus, servo_id: int) -> None:
    """Reboot a servo and return once it answers again; HardwareError after REBOOT_TIMEOUT."""
    bus.reboot(servo_id)
    deadline = time.monotonic() + REBOOT_TIMEOUT
    while bus.find_silent([servo_id], tries=1) is not None:
        if time.monotonic() > deadline:
            raise HardwareError(f"{bus.servo(servo_id)}: no answer {REBOOT_TIMEOUT:g} s after reboot")
        time.sleep(0.01)


class ArmServos:
    """The servos of `arm` on `port` (at `baudrate`, the arm file's when None), opened as they are.

    Use as a context manager: the port opens and every joint's servo is pinged and its model
    checked (SetupError for a port that cannot be had, HardwareError for a servo that does not
    answer or is another model); the port closes on exit, the torque left as it is.
    """

    def __init__(self, arm: ArmSpec, port: str, *, baudrate: int | None = None, retries: int = 3):
        self.arm = arm
        self.joints = arm.joints
        self.bus = DynamixelBus(port, baudrate or arm.bus.baudrate, retries=retries,
                                labels={j.servo.id: j.name for j in arm.joints},
                                models=[model_of(j) for j in arm.joints])
        self.servos: tuple[ServoInfo, ...] = ()
        self._blocks: tuple[Block, ...] = ()  # each servo's state block, laid out by its own model
        self._reader = None

    def __enter__(self) -> ArmServos:
        self.bus.open()
        try:
            self.servos = tuple(identified(self.bus, j, self.bus.ping(j.servo.id)) for j in self.joints)
            self._blocks = tuple(s.model.block(STATE_FIRST, STATE_LAST) for s in self.servos)
            self._reader = self.bus.sync_reader(self._blocks[0], [s.id for s in self.servos],  # the X-series
                                                fast_sync_read_usable(self.servos))  # lay it out alike
        except BaseException:
            self.bus.close()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self.bus.close()

    def select(self, joints: Sequence[str] = ()) -> list[ServoInfo]:
        """The servos of the named joints (all when none is named); InputError listing the joints."""
        unknown = [name for name in joints if name not in self.arm.joint_names]
        if unknown:
            raise InputError(f"unknown joint(s) {', '.join(unknown)}; the arm {self.arm.name} has: "
                             f"{', '.join(self.arm.joint_names)}")
        return [s for s in self.servos if not joints or s.joint in joints]

    def read(self) -> dict[str, ServoReading]:
        """Joint -> its servo's state, from one sync read (and Hardware_Error_Status where alerted)."""
        self.bus.sync_read(self._reader, "reading the servo state", raise_alerts=False)
        readings = {}
        for servo, joint, block in zip(self.servos, self.joints, self._blocks):
            raw = block.decode(self._reader.data_dict[servo.id])
            effort = servo.model.effort_register.name
            sense, model = joint.servo.direction, servo.model
            errors = ()
            if is_alert(self._reader.errors.get(servo.id, 0)):
                errors = decode_hardware_error(self.bus.hardware_error_status(servo.id))
            readings[servo.joint] = ServoReading(
                position=ticks_to_radians(raw["Present_Position"], offset=joint.servo.offset, direction=sense,
                                          resolution=model.resolution),
                velocity=sense * raw["Present_Velocity"] * model.velocity_unit,
                current=None if model.current_unit is None else sense * raw[effort] * model.current_unit,
                load=None if model.load_unit is None else sense * raw[effort] * model.load_unit,
                temperature=float(raw["Present_Temperature"]),
                voltage=raw["Present_Input_Voltage"] * VOLTAGE_UNIT,
                errors=errors)
        return readings

    def torque(self, servos: Iterable[ServoInfo], on: bool) -> None:
        """Torque on (holding where each servo is: Goal_Position := Present_Position first) or off."""
        for servo in servos:
            if on:
                present = self.bus.read(servo.id, servo.model.register("Present_Position"))
                self.bus.write(servo.id, servo.model.register("Goal_Position"), present)
            self.bus.torque(servo.id, on)

    def torque_enabled(self) -> dict[str, bool]:
        """Joint -> whether its servo's Torque_Enable (64) is 1, read back off the bus."""
        return {s.joint: bool(self.bus.read(s.id, TORQUE_ENABLE, raise_alerts=False)) for s in self.servos}

    def hardware_errors(self, servos: Iterable[ServoInfo]) -> dict[str, tuple[str, ...]]:
        """Joint -> the names of its servo's set Hardware_Error_Status bits (empty when none)."""
        return {s.joint: decode_hardware_error(self.bus.hardware_error_status(s.id)) for s in servos}

    def reboot(self, servo: ServoInfo) -> None:
        """Reboot one servo and wait until it answers again (its torque comes back off, RAM at defaults)."""
        rebooted(self.bus, servo.id)
