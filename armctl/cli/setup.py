"""`armctl setup`: give each servo its joint's id and the arm file's baud rate.

With only one joint's servo on the bus, `setup --joint NAME` finds it at any baud rate its
model has and dynamixel-sdk can open (a broadcast ping at each), writes ID (7) and Baud Rate (8)
with torque off (both are EEPROM), and confirms by a ping at the new id and rate. It refuses
when more than one servo answers, or when the one that answers is another model than the arm
file says. Without --joint it walks through the joints in order, asking to connect each
servo alone.
"""

from __future__ import annotations

import sys
from typing import NamedTuple

from armctl.cli.common import EXIT_FAULT, EXIT_OK, report, setup_logging
from armctl.cli.scan import ping_all
from armctl.config.arm import ArmSpec, JointSpec
from armctl.config.arm_file import find_arm, load_arm
from armctl.dynamixel.baud import baud_rate_value, baud_rates, check_baud_rate
from armctl.dynamixel.table import MODELS_BY_NAME, MODELS_BY_NUMBER
from armctl.errors import ArmctlError, HardwareError, SetupError
from armctl.hardware.dynamixel.bus import DynamixelBus

NAME = "setup"
HELP = "give servos their joints' ids and the arm file's baud rate, one servo on the bus at a time"


class Found(NamedTuple):
    """A servo that answered a broadcast ping."""

    baudrate: int  # [bit/s]
    id: int
    model: str  # model name, or "model-<number>" for one armctl does not know


class Change(NamedTuple):
    """What setup did to one servo."""

    joint: str
    model: str
    old: Found
    new_id: int
    new_baudrate: int  # [bit/s]

    def describe(self) -> str:
        parts = [f"id {self.old.id} -> {self.new_id}" if self.old.id != self.new_id else f"id {self.new_id}",
                 f"baud {self.old.baudrate} -> {self.new_baudrate}" if self.old.baudrate != self.new_baudrate
                 else f"baud {self.new_baudrate}"]
        changed = self.old.id != self.new_id or self.old.baudrate != self.new_baudrate
        return (f"{self.joint} ({self.model}): {', '.join(parts)}"
                + (f"; answers a ping at id {self.new_id}, {self.new_baudrate} bit/s" if changed
                   else ": already so, nothing changed"))


def add_arguments(parser) -> None:
    parser.add_argument("--arm", required=True, help="arm file or preset: the ids and the baud rate to give")
    parser.add_argument("--port", required=True, metavar="DEV", help="serial port of the bus, e.g. /dev/ttyUSB0")
    parser.add_argument("--baud", type=int, nargs="+", metavar="N",
                        help="baud rates to look for the servo at [bit/s] (default: every rate its model has and "
                             "dynamixel-sdk can open)")
    parser.add_argument("--joint", metavar="NAME", help="set up this joint's servo only (alone on the bus)")
    parser.add_argument("--yes", action="store_true", help="do not ask to connect each servo (all joints)")


def find_servos(port: str, rates) -> list[Found]:
    """Every servo that answers a broadcast ping at any of `rates` [bit/s]."""
    found = []
    for rate in rates:
        bus = DynamixelBus(port, rate)
        bus.open()
        try:
            found += [Found(*row[:3]) for row in ping_all(bus)]
        finally:
            bus.close()
    return found


def lone_servo(joint: JointSpec, port: str, rates) -> Found:
    """The one servo on the bus, of the joint's model; SetupError if none, several, or another model."""
    found = find_servos(port, rates)
    if not found:
        raise HardwareError(f"no servo answered on {port} at {', '.join(map(str, rates))} bit/s; check the power "
                            f"and the cable of {joint.name}'s servo")
    if len(found) > 1:
        listed = ", ".join(f"id {f.id} at {f.baudrate}" for f in found)
        raise SetupError(f"{len(found)} servos answer ({listed}); connect {joint.name}'s servo alone and try again")
    servo = found[0]
    if servo.model != joint.servo.model:
        raise SetupError(f"the servo on the bus (id {servo.id} at {servo.baudrate}) is a {servo.model}; the arm "
                         f"file gives {joint.name} a {joint.servo.model}: connect that one, or fix the arm file")
    return servo


def set_up(joint: JointSpec, spec: ArmSpec, port: str, rates) -> Change:
    """Give the lone servo on the bus `joint`'s id and the arm file's baud rate; confirm by ping."""
    servo = lone_servo(joint, port, rates)
    model = MODELS_BY_NAME[joint.servo.model]
    new_id, new_rate = joint.servo.id, spec.bus.baudrate
    change = Change(joint.name, model.name, servo, new_id, new_rate)
    if (servo.id, servo.baudrate) == (new_id, new_rate):
        return change
    bus = DynamixelBus(port, servo.baudrate, labels={servo.id: joint.name})
    bus.open()
    try:
        bus.torque(servo.id, False)  # ID and Baud Rate are EEPROM: locked while torque is on
        if servo.id != new_id:
            bus.write_unanswered(servo.id, model.register("ID"), new_id)
            _confirm(bus, new_id, model.number, f"after writing ID {new_id}")
        if servo.baudrate != new_rate:
            bus.write_unanswered(new_id, model.register("Baud_Rate"), baud_rate_value(new_rate))
    finally:
        bus.close()
    bus = DynamixelBus(port, new_rate)
    bus.open()
    try:
        _confirm(bus, new_id, model.number, f"after writing Baud Rate {new_rate}")
    finally:
        bus.close()
    return change


def _confirm(bus: DynamixelBus, servo_id: int, number: int, when: str) -> None:
    """HardwareError unless servo `servo_id` answers a ping on `bus` with model `number`."""
    try:
        answered = bus.ping(servo_id)
    except HardwareError as e:
        raise HardwareError(f"{when}, no servo answers at id {servo_id}, {bus.baudrate} bit/s ({e}); run "
                            "`armctl scan` to see where it is") from None
    if answered != number:
        model = MODELS_BY_NUMBER.get(answered)
        raise HardwareError(f"{when}, id {servo_id} answers as {model.name if model else answered}")


def run(args) -> int:
    setup_logging()
    try:
        spec = load_arm(find_arm(args.arm))
        joints = spec.joints if args.joint is None else (spec.joint(args.joint),)
        for rate in args.baud or ():
            check_baud_rate(rate)
    except KeyError as e:
        print(f"armctl setup: --joint {args.joint}: {e.args[0]}", file=sys.stderr)
        return 2
    except ArmctlError as e:
        return report(e)
    for joint in joints:
        rates = args.baud or baud_rates([MODELS_BY_NAME[joint.servo.model]])
        if args.joint is None and not args.yes:
            try:
                input(f"Connect only {joint.name}'s servo ({joint.servo.model}; it becomes id {joint.servo.id} at "
                      f"{spec.bus.baudrate} bit/s) to {args.port}, then press Enter: ")
            except (EOFError, KeyboardInterrupt):
                print("\narmctl setup: stopped", file=sys.stderr)
                return EXIT_FAULT
        try:
            print(set_up(joint, spec, args.port, rates).describe(), flush=True)
        except SetupError as e:
            print(f"armctl setup: {e}; nothing was changed", file=sys.stderr)
            return 2
        except HardwareError as e:
            print(f"armctl setup: {e}", file=sys.stderr)
            return EXIT_FAULT
    return EXIT_OK
