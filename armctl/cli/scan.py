"""`armctl scan`: find Dynamixel servos on a bus by broadcast ping at each baud rate asked.

Prints one line per servo found: baud rate, id, model name, firmware version. By default it
tries every rate an X-series servo can be set to and dynamixel-sdk can open
(`armctl.dynamixel.baud`). Each servo answers at its own Baud Rate (8) only, on the virtual bus
too (it reads the speed the client set on its pseudo-terminal), so a servo is listed once.

With `--arm` it compares the bus with the arm file instead: each joint's servo found, missing,
of the wrong model or at the wrong baud rate, with what fixes it; exit 1 when anything differs.
"""

from __future__ import annotations

import argparse
import sys

from armctl.cli.common import EXIT_FAULT, EXIT_OK, load_arm_option, report
from armctl.cli.remote import add_endpoint_arguments, endpoints, endpoints_tried
from armctl.errors import ArmctlError, HardwareError, InputError
from armctl.hardware.dynamixel.bus import DynamixelBus
from armctl.dynamixel.baud import baud_rates, check_baud_rate
from armctl.dynamixel.table import MODELS_BY_NUMBER

NAME = "scan"
HELP = "find servos on a bus: id, model, firmware (broadcast ping at each baud rate)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--port", metavar="DEV", help="serial device, e.g. /dev/ttyUSB0")
    parser.add_argument("--baud", type=int, nargs="+", metavar="N",
                        help="baud rates to try [bit/s] (default: %s); with --arm one rate, by default the arm "
                             "file's"
                        % " ".join(map(str, baud_rates())))
    parser.add_argument("--arm", help="compare the bus with this arm file or preset: each joint found, missing, "
                                      "wrong model or wrong baud, with the fix; exit 1 when anything differs")
    served = parser.add_argument_group("served arms (`armctl serve`; docs/remote.md)")
    served.add_argument("--remote", action="store_true", help="list the served arms and their state instead")
    add_endpoint_arguments(served)


def ping_all(bus: DynamixelBus) -> list[tuple[int, int, str, int]]:
    """Broadcast ping on an open bus: (baud, id, model name, firmware) for every answer."""
    rows = []
    for servo_id, (number, firmware) in bus.broadcast_ping().items():
        rows.append((bus.baudrate, servo_id, _model_name(number), firmware))
    return rows


def run(args: argparse.Namespace) -> int:
    if args.remote:
        return scan_remote(args)
    if not args.port:
        print("armctl scan: --port DEV is required (or --remote)", file=sys.stderr)
        return 2
    if args.arm:
        try:
            return compare(args)
        except ArmctlError as e:
            return report(e)
    bauds = args.baud or baud_rates()
    try:
        for baud in bauds:
            check_baud_rate(baud)
    except InputError as e:
        print(f"armctl scan: {e}", file=sys.stderr)
        return 2
    rows = []
    for baud in bauds:
        bus = DynamixelBus(args.port, baud)
        try:
            bus.open()
        except HardwareError as e:  # missing device, no permission, busy
            print(f"armctl scan: {e}", file=sys.stderr)
            return 2
        try:
            rows += ping_all(bus)
        except HardwareError as e:
            print(f"armctl scan: {e}", file=sys.stderr)
            return 1
        finally:
            bus.close()
    if not rows:
        print(f"armctl scan: no servo answered on {args.port} at {', '.join(map(str, bauds))} bit/s; "
              "check the power supply and cable, and that the servos speak Protocol 2.0", file=sys.stderr)
        return 1
    print(f"{'baud':>8}  {'id':>3}  {'model':<12}  firmware")
    for baud, servo_id, model, firmware in rows:
        print(f"{baud:>8}  {servo_id:>3}  {model:<12}  {firmware:>8}")
    return 0


def _answers(port: str, baud: int) -> dict[int, tuple[int, int]]:
    """Broadcast ping at one baud rate: id -> (model number, firmware); SetupError if the port cannot be had."""
    bus = DynamixelBus(port, baud)
    bus.open()
    try:
        return bus.broadcast_ping()
    finally:
        bus.close()


def compare(args: argparse.Namespace) -> int:
    """`scan --arm`: one line per joint (found / missing / wrong model / wrong baud, and the fix)."""
    spec = load_arm_option(args.arm)
    if args.baud and len(args.baud) > 1:
        raise InputError("--baud with --arm: give one rate (the bus's), or none for the arm file's")
    baud = args.baud[0] if args.baud else spec.bus.baudrate
    check_baud_rate(baud)
    found = _answers(args.port, baud)
    elsewhere: dict[int, tuple[int, int, int]] = {}  # id -> (baud, model, firmware) at another rate
    if any(j.servo.id not in found for j in spec.joints):
        for other in baud_rates():
            if other != baud:
                for servo_id, (number, firmware) in _answers(args.port, other).items():
                    elsewhere.setdefault(servo_id, (other, number, firmware))
    arm_file = spec.source or args.arm
    setup = f"armctl setup --arm {args.arm} --port {args.port}"  # gives a lone servo its joint's id and baud
    differs = False
    print(f"{args.port} at {baud} bit/s against {spec.name} ({arm_file}):")
    width = max(len(j.name) for j in spec.joints)
    for joint in spec.joints:
        servo_id, expected = joint.servo.id, joint.servo.model
        if servo_id in found:
            model = _model_name(found[servo_id][0])
            if model == expected:
                line = f"found {expected}, firmware {found[servo_id][1]}"
            else:
                line = (f"wrong model: the bus reports {model}; set `model: {model}` for joint {joint.name} in "
                        f"{arm_file}, or fit a {expected} with id {servo_id}")
        elif servo_id in elsewhere:
            other, number, _ = elsewhere[servo_id]
            line = (f"wrong baud: answers at {other} bit/s, not {baud}; set its Baud Rate to {baud}: connect it "
                    f"alone, then `{setup} --joint {joint.name}`")
        else:
            line = (f"missing: no servo {servo_id} answers at any baud rate; check its power and cable; if it has "
                    f"another id (`armctl scan --port {args.port}` lists them), connect it alone, then "
                    f"`{setup} --joint {joint.name}`")
        differs |= not line.startswith("found")
        print(f"  {joint.name:<{width}}  id {servo_id:>3}  {line}")
    strays = sorted(set(found) - set(spec.servo_ids))
    for servo_id in strays:
        print(f"  {'(none)':<{width}}  id {servo_id:>3}  not in the arm file: {_model_name(found[servo_id][0])}; "
              "remove it from the bus or give it a joint")
    if differs or strays:
        print("the bus differs from the arm file", file=sys.stderr)
        return EXIT_FAULT
    print("the bus matches the arm file")
    return EXIT_OK


def _model_name(number: int) -> str:
    model = MODELS_BY_NUMBER.get(number)
    return model.name if model else f"model {number}"


def scan_remote(args) -> int:
    """`armctl scan --remote`: one line per served arm: its name, arm, state, joints and backend."""
    from armctl.remote.client import RemoteArm, served_arms

    try:
        found = served_arms(endpoints(args))
        if not found:
            print(f"armctl scan: no served arm answered through {endpoints_tried(args)}; start one with `armctl "
                  "serve --arm ARM --sim --name NAME`", file=sys.stderr)
            return EXIT_FAULT
        from armctl.remote.session import client_endpoints, client_session

        session = client_session(client_endpoints(endpoints(args)))
        try:
            states = [RemoteArm(name, endpoints(args), session=session).state() for name in found]
        finally:
            session.close()
    except ArmctlError as e:
        return report(e)
    width = max(len("name"), *(len(s["name"]) for s in states))
    arm_width = max(len("arm"), *(len(s["arm"]) for s in states))
    print(f"{'name':<{width}}  {'arm':<{arm_width}}  {'state':<7}  joints  backend")
    for s in states:
        print(f"{s['name']:<{width}}  {s['arm']:<{arm_width}}  {s['state']:<7}  {len(s['joints']):>6}  {s['backend']}")
    return EXIT_OK
