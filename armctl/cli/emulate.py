"""`armctl emulate`: a virtual Dynamixel bus on a pseudo-terminal, backed by the simulation.

Prints the device path (e.g. /dev/pts/5) as the first line of stdout and serves until
Ctrl-C or SIGTERM (exit 0). With --stats FILE, the instruction counts are written there as
JSON on exit. With --lone-servo JOINT only that joint's servo is on the bus, as it leaves the
factory (its model's default ID and Baud Rate: id 1 at 57600 bit/s): what `armctl setup` meets.
"""

from __future__ import annotations

import argparse
import json
import re
import signal
import sys
import threading
from pathlib import Path

from armctl.dynamixel.registers import HARDWARE_ERROR_BITS
from armctl.errors import ArmctlError, ConfigError

NAME = "emulate"
HELP = "start a virtual Dynamixel bus on a pseudo-terminal, backed by the simulation; print its device path"

_REMOVAL = re.compile(r"^(\d+)@(\d+(?:\.\d*)?)$")
_ERROR = re.compile(r"^(\d+):(\d+)@(\d+(?:\.\d*)?)$")


def _fraction(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a fraction in [0, 1], got {text!r}") from None
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"expected a fraction in [0, 1], got {text}")
    return value


def _non_negative(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}") from None
    if not value >= 0.0:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text}")
    return value


def _removal(text: str):
    from armctl.emulator.faults import ServoRemoval

    match = _REMOVAL.match(text)
    if not match:
        raise argparse.ArgumentTypeError(f"expected ID@T (servo id, seconds), e.g. 3@2.5; got {text!r}")
    return ServoRemoval(int(match[1]), float(match[2]))


def _error(text: str):
    from armctl.emulator.faults import ErrorInjection

    match = _ERROR.match(text)
    if not match:
        raise argparse.ArgumentTypeError(f"expected ID:BIT@T (servo id, error bit, seconds), e.g. 2:5@1; "
                                         f"got {text!r}")
    try:
        return ErrorInjection(int(match[1]), int(match[2]), float(match[3]))
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--arm", default="armctl-4", help="arm preset name or arm file (default: armctl-4)")
    parser.add_argument("--ideal", action="store_true",
                        help="ideal trapezoidal-profile servos instead of the MuJoCo simulation")
    parser.add_argument("--drop", type=_fraction, default=0.0, metavar="FRACTION",
                        help="fraction of status packets never sent (seeded)")
    parser.add_argument("--corrupt", type=_fraction, default=0.0, metavar="FRACTION",
                        help="fraction of status packets with one bit flipped (seeded)")
    parser.add_argument("--latency", type=_non_negative, default=0.0, metavar="MS",
                        help="extra delay before every status packet [ms]")
    parser.add_argument("--remove-servo", type=_removal, action="append", default=[], metavar="ID@T",
                        help="servo ID stops answering T seconds after start (repeatable)")
    bits = ", ".join(f"{bit} {name}" for bit, name in HARDWARE_ERROR_BITS.items())
    parser.add_argument("--error", type=_error, action="append", default=[], metavar="ID:BIT@T",
                        help=f"raise Hardware Error Status bit BIT on servo ID at T seconds (repeatable; {bits})")
    parser.add_argument("--overload-time", type=_non_negative, default=1.0, metavar="S",
                        help="seconds above stall torque before the overload error (default 1)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the fault random generator")
    parser.add_argument("--lone-servo", metavar="JOINT",
                        help="serve only JOINT's servo, with its factory id and baud rate (1 at 57600 bit/s), to "
                             "rehearse `armctl setup`")
    parser.add_argument("--stats", type=Path, metavar="FILE", help="write instruction counts as JSON on exit")


def as_shipped(arm, joint_name: str):
    """An arm of `joint_name` alone whose servo has its model's factory ID (7) and Baud Rate (8);
    ValueError naming the joints if the arm has no such joint."""
    import dataclasses

    from armctl.config.arm import BusSpec
    from armctl.dynamixel.baud import BAUD_RATE_VALUES
    from armctl.dynamixel.table import MODELS_BY_NAME

    try:
        joint = arm.joint(joint_name)
    except KeyError as e:
        raise ValueError(f"--lone-servo {joint_name}: {e.args[0]}") from None
    model = MODELS_BY_NAME[joint.servo.model]
    servo = dataclasses.replace(joint.servo, id=model.register("ID").default)
    return dataclasses.replace(arm, joints=(dataclasses.replace(joint, servo=servo),), obstacles=(), poses=(),
                               bus=BusSpec(baudrate=BAUD_RATE_VALUES[model.register("Baud_Rate").default]))


def run(args: argparse.Namespace) -> int:
    from armctl.config import find_arm, load_arm
    from armctl.emulator.faults import Faults
    from armctl.emulator.server import BusServer

    try:
        arm = load_arm(find_arm(args.arm))
        if args.lone_servo:
            arm = as_shipped(arm, args.lone_servo)
        faults = Faults(drop=args.drop, corrupt=args.corrupt, latency=args.latency / 1000.0,
                        removals=tuple(args.remove_servo), errors=tuple(args.error), seed=args.seed)
        ids = {j.servo.id for j in arm.joints}
        unknown = sorted({f.servo_id for f in (*faults.removals, *faults.errors)} - ids)
        if unknown:
            raise ValueError(f"no servo with id {', '.join(map(str, unknown))} in arm {arm.name}; "
                             f"ids: {', '.join(map(str, sorted(ids)))}")
    except (ConfigError, ValueError) as e:
        print(f"armctl emulate: {e}", file=sys.stderr)
        return 2
    if args.ideal:
        from armctl.hardware.profile import ProfileBackend

        backend = ProfileBackend(arm)
    else:
        from armctl.hardware.mujoco.backend import MujocoBackend

        backend = MujocoBackend(arm)

    stop = threading.Event()  # SIGTERM and Ctrl-C stop it cleanly from here on, whenever they come
    previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGTERM, signal.SIGINT)}
    bus = BusServer(arm, backend=backend, faults=faults, overload_time=args.overload_time)
    try:
        bus.start()
        print(bus.port, flush=True)
        print(f"serving {len(arm.joints)} servos of {arm.name} "
              f"({'ideal profiles' if args.ideal else 'MuJoCo'}); Ctrl-C to stop", file=sys.stderr, flush=True)
        while not stop.wait(0.2) and bus.serving:
            pass
        if bus.failure is not None:
            print(f"armctl emulate: the bus stopped: {bus.failure}", file=sys.stderr)
            return 1
    except ArmctlError as e:
        print(f"armctl emulate: {e}", file=sys.stderr)
        return 1
    finally:
        bus.stop()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if args.stats is not None:
            args.stats.write_text(json.dumps(bus.stats(), indent=2, sort_keys=True) + "\n")
    return 0
