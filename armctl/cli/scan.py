"""`armctl scan`: find Dynamixel servos on a bus by broadcast ping at each baud rate asked.

Prints one line per servo found: baud rate, id, model name, firmware version. By default it
tries every rate an X-series servo can be set to and dynamixel-sdk can open
(`armctl.dynamixel.baud`). Each servo answers at its own Baud Rate (8) only, on the virtual bus
too (it reads the speed the client set on its pseudo-terminal), so a servo is listed once.
"""

from __future__ import annotations

import argparse
import sys

from armctl.errors import HardwareError, InputError
from armctl.hardware.dynamixel.bus import DynamixelBus
from armctl.dynamixel.baud import baud_rates, check_baud_rate
from armctl.dynamixel.table import MODELS_BY_NUMBER

NAME = "scan"
HELP = "find servos on a bus: id, model, firmware (broadcast ping at each baud rate)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--port", required=True, metavar="DEV", help="serial device, e.g. /dev/ttyUSB0")
    parser.add_argument("--baud", type=int, nargs="+", metavar="N",
                        help="baud rates to try [bit/s] (default: %s)" % " ".join(map(str, baud_rates())))


def ping_all(bus: DynamixelBus) -> list[tuple[int, int, str, int]]:
    """Broadcast ping on an open bus: (baud, id, model name, firmware) for every answer."""
    rows = []
    for servo_id, (number, firmware) in bus.broadcast_ping().items():
        model = MODELS_BY_NUMBER.get(number)
        rows.append((bus.baudrate, servo_id, model.name if model else f"model-{number}", firmware))
    return rows


def run(args: argparse.Namespace) -> int:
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
