"""`armctl torque on|off [JOINT ...]`: switch the torque of all joints' servos, or of the named ones.

Torque on holds each servo where it is (its goal set to its present position first). Nothing else
is written; the torque states are read back off the bus and printed.
"""

from __future__ import annotations

from armctl.cli.common import EXIT_OK, add_bus_arguments, arm_servos, report
from armctl.errors import ArmctlError

NAME = "torque"
HELP = "switch torque on (holding where each joint is) or off, on all joints or the named ones"


def add_arguments(parser) -> None:
    parser.add_argument("state", choices=("on", "off"), help="on: hold; off: the joints go limp")
    parser.add_argument("joints", nargs="*", metavar="JOINT", help="joints to switch (default: all)")
    add_bus_arguments(parser)


def run(args) -> int:
    try:
        with arm_servos(args) as servos:
            chosen = servos.select(args.joints)
            servos.torque(chosen, args.state == "on")
            enabled = servos.torque_enabled()
    except ArmctlError as e:
        return report(e)
    width = max(map(len, enabled))
    for joint, on in enabled.items():
        print(f"{joint:<{width}}  torque {'on' if on else 'off'}")
    return EXIT_OK
