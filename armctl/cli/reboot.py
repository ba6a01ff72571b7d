"""`armctl reboot [JOINT ...]`: reboot the servos that report a hardware error, or the named ones.

A reboot clears Hardware_Error_Status; the servo comes back with torque off and its RAM at the
factory values (EEPROM kept). Says which errors each reboot cleared; exit 1 if one is still set.
"""

from __future__ import annotations

import sys

from armctl.cli.common import EXIT_FAULT, EXIT_OK, add_bus_arguments, arm_servos, report
from armctl.errors import ArmctlError

NAME = "reboot"
HELP = "reboot the servos that report a hardware error (or the named ones); say which errors were cleared"


def add_arguments(parser) -> None:
    parser.add_argument("joints", nargs="*", metavar="JOINT", help="joints to reboot (default: those with an error)")
    add_bus_arguments(parser)


def run(args) -> int:
    try:
        with arm_servos(args) as servos:
            chosen = servos.select(args.joints)
            before = servos.hardware_errors(chosen)
            rebooting = [s for s in chosen if args.joints or before[s.joint]]
            for servo in rebooting:
                servos.reboot(servo)
            after = servos.hardware_errors(rebooting)
    except ArmctlError as e:
        return report(e)
    if not rebooting:
        print("no servo reports a hardware error; nothing was rebooted")
        return EXIT_OK
    for servo in rebooting:
        was, now = before[servo.joint], after[servo.joint]
        cleared = [name for name in was if name not in now]
        said = f"cleared: {', '.join(cleared)}" if cleared else "no error to clear"
        still = f"; still set: {', '.join(now)}" if now else ""
        print(f"{servo.joint} (id {servo.id}): rebooted, {said}{still}; torque off")
    if any(after.values()):
        print("armctl: a hardware error came back after the reboot: check the cause (load, supply voltage, "
              "temperature) before torque on", file=sys.stderr)
        return EXIT_FAULT
    return EXIT_OK
