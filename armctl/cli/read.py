"""`armctl read`: one table of every joint's angle, velocity, current (or load), temperature, input
voltage and hardware errors; `--watch [HZ]` refreshes it in place, `--json` prints one object a sample.

On a bus (`--port`) each sample is one sync read (`hardware.dynamixel.servos.ArmServos.read`), and
nothing is written: a holding arm keeps holding. Without --port it reads the simulation at the
arm's `home` pose, and says so. JSON is always SI: radians, rad/s, A, °C, V.
"""

from __future__ import annotations

import json
import math
import sys
import time

from armctl.cli.common import EXIT_OK, add_bus_arguments, arm_servos, load_arm_option, report
from armctl.cli.remote import add_endpoint_arguments, endpoints
from armctl.config.arm import UNITS
from armctl.errors import ArmctlError, InputError

NAME = "read"
HELP = "read every joint: angle, velocity, current or load, temperature, voltage, hardware errors"
WATCH_RATE = 5.0  # [Hz] of --watch without a rate


def add_arguments(parser) -> None:
    add_bus_arguments(parser, port_required=False, arm_required=False)
    parser.add_argument("--units", choices=tuple(UNITS), help="angle unit of the table (default: the arm file's)")
    parser.add_argument("--watch", type=float, nargs="?", const=WATCH_RATE, metavar="HZ",
                        help=f"refresh in place until Ctrl-C, HZ times a second (default {WATCH_RATE:g})")
    parser.add_argument("--json", action="store_true", help="one JSON object per sample, one line each")
    served = parser.add_argument_group("a served arm (`armctl serve`; docs/remote.md)")
    served.add_argument("--remote", metavar="NAME", help="read the arm served as NAME (no --arm, --port)")
    add_endpoint_arguments(served)


def sample_json(t: float, readings) -> str:
    """One sample as the JSON line `--json` prints: {"t": s, "joints": {name: {...}}}, SI units."""
    return json.dumps({"t": round(t, 6), "joints": {name: {
        "position": r.position, "velocity": r.velocity, "current": r.current, "temperature": r.temperature,
        "voltage": r.voltage, "errors": list(r.errors)} for name, r in readings.items()}})


def table(readings, unit) -> list[str]:
    """The lines of the table, angles in `unit` (config.arm.AngleUnit)."""
    def shown(value, form):
        return "-" if value is None else format(value, form)

    names = list(readings)
    width = max(len("joint"), *map(len, names))
    lines = [f"{'joint':<{width}}  {'angle [' + unit.name + ']':>12}  {'velocity [' + unit.name + '/s]':>16}  "
             f"{'current/load':>12}  {'temp [°C]':>9}  {'voltage [V]':>11}  errors"]
    for name in names:
        r = readings[name]
        effort = f"{r.current:.3f} A" if r.current is not None else \
            f"{100 * r.load:.1f} %" if r.load is not None else "-"
        lines.append(f"{name:<{width}}  {r.position / unit.radians:>12.2f}  {r.velocity / unit.radians:>16.2f}  "
                     f"{effort:>12}  {shown(r.temperature, '.0f'):>9}  {shown(r.voltage, '.1f'):>11}  "
                     f"{', '.join(r.errors) or '-'}")
    return lines


def simulated(spec) -> dict:
    """Joint -> ServoReading of the simulation at the `home` pose (current or load from the motor torque)."""
    from armctl.cli.run import home_angles
    from armctl.hardware.dynamixel.servos import readings_of
    from armctl.hardware.mujoco.backend import MujocoBackend

    with MujocoBackend(spec) as sim:
        sim.set_positions(home_angles(spec))
        return readings_of(spec, sim.read())


def run(args) -> int:
    if args.remote is not None:
        return read_remote(args)
    try:
        if args.arm is None:
            raise InputError("armctl read: --arm ARM is required (or --remote NAME)")
        spec = load_arm_option(args.arm)
        unit = UNITS[args.units] if args.units else spec.units
        if args.watch is not None and not (math.isfinite(args.watch) and args.watch > 0):
            raise InputError(f"--watch {args.watch:g}: expected a positive number of Hz")
        if not args.port:
            if args.watch is not None:
                raise InputError("--watch needs --port: nothing moves the simulated arm")
            print(f"simulation of {spec.name} at its home pose (give --port to read the servos)", file=sys.stderr)
            show(args, unit, 0.0, simulated(spec), 0)
            return EXIT_OK
        return _read_bus(args, unit)
    except ArmctlError as e:
        return report(e)


def _read_bus(args, unit) -> int:
    try:
        with arm_servos(args) as servos:
            start = next_sample = time.monotonic()
            lines = 0
            while True:
                readings = servos.read()
                lines = show(args, unit, time.monotonic() - start, readings, lines)
                if args.watch is None:
                    return EXIT_OK
                next_sample += 1.0 / args.watch
                time.sleep(max(0.0, next_sample - time.monotonic()))
    except KeyboardInterrupt:  # how --watch ends
        print()
        return EXIT_OK


def show(args, unit, t: float, readings, lines: int) -> int:
    """Print one sample (over the previous table, when watching); the lines printed."""
    if args.json:
        print(sample_json(t, readings), flush=True)
        return 0
    text = table(readings, unit)
    if not sys.stdout.isatty():  # a file or a pipe: one table after the other
        print("\n".join(text), end="\n\n" if args.watch is not None else "\n", flush=True)
        return 0
    if lines:
        sys.stdout.write(f"\x1b[{lines}F")  # back to the first line of the previous table
    print("\n".join(line + "\x1b[K" for line in text), flush=True)  # each line cleared to its end
    return len(text)


def read_remote(args) -> int:
    """`armctl read --remote NAME [--json] [--watch [HZ]] [--units U]`."""
    from armctl.config.arm import UNITS
    from armctl.hardware.dynamixel.servos import ServoReading
    from armctl.remote.client import RemoteArm

    try:
        if args.arm or args.port or args.baud:
            raise InputError("--arm, --port and --baud with --remote: the served arm is the arm, on its own bus")
        with RemoteArm(args.remote, endpoints(args)) as arm:
            state = arm.state()
            unit = UNITS[args.units or state["units"]]
            print(f"{args.remote}: {state['arm']}, {state['backend']}, {state['state']}", file=sys.stderr)
            start, next_sample, lines = state["t"], time.monotonic(), 0
            while True:
                readings = {joint: ServoReading(**{**r, "errors": tuple(r["errors"])})
                            for joint, r in state["readings"].items()}
                lines = show(args, unit, state["t"] - start, readings, lines)
                if args.watch is None:
                    return EXIT_OK
                next_sample += 1.0 / args.watch
                time.sleep(max(0.0, next_sample - time.monotonic()))
                state = arm.state()
    except ArmctlError as e:
        return report(e)
    except KeyboardInterrupt:  # how --watch ends
        print()
        return EXIT_OK
