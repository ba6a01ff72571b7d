"""`armctl calibrate --out NEW.yaml`: zero the arm into a copy of its arm file.

Torque off; the user puts the arm in its zero pose (every joint at 0, docs/arm-files.md
"Zero pose"); every servo is read, and each joint's `offset` becomes the servo angle it reads
there, so that this pose reads 0. Then, unless --yes, the user moves each joint a little in
its positive sense and `direction` follows from the sign the servo saw. The copy keeps every
other byte of the arm file (`armctl.config.arm_rewrite`); the servos' own Homing Offset (20)
and Drive Mode (10) are left alone: the arm file stays the one place of truth.

Units: offsets are servo angles from the centre tick [rad] (`armctl.dynamixel.units`), written
in the arm file's `units`.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np
import yaml

from armctl.cli.common import EXIT_FAULT, EXIT_OK, check_output_path, report, setup_logging
from armctl.config.arm import UNITS, ArmSpec, ServoSpec, check_travel
from armctl.config.arm_file import find_arm, load_arm
from armctl.config.arm_rewrite import rewrite_servos
from armctl.dynamixel.baud import check_baud_rate
from armctl.dynamixel.table import MODELS_BY_NAME
from armctl.errors import ArmctlError, InputError, SetupError

NAME = "calibrate"
HELP = "zero the arm: write a copy of the arm file whose offsets make the present pose read 0 (and directions)"

MIN_MOVE = math.radians(2.0)  # [rad] a joint moved less than this to show its direction: asked again
TRIES = 3  # times a joint is asked to move before its direction is left as it was
_DECIMALS = {"deg": 3, "rad": 6}  # offsets written to 0.001° (a tick is 0.088°), or 1e-6 rad

Ask = Callable[[str], str]  # shows a prompt, returns the line typed (the CLI's input)


class JointCalibration(NamedTuple):
    """One joint's calibration: offsets [rad] in the servo's sense, directions ±1."""

    name: str
    old_offset: float
    offset: float
    old_direction: int
    direction: int


def add_arguments(parser) -> None:
    parser.add_argument("--arm", required=True, help="arm file or preset of the arm on the bus")
    parser.add_argument("--port", required=True, metavar="DEV", help="serial port of the bus, e.g. /dev/ttyUSB0")
    parser.add_argument("--baud", type=int, metavar="N", help="bus baud rate (default: the arm file's)")
    parser.add_argument("--out", required=True, metavar="NEW.yaml", help="the calibrated copy of the arm file")
    parser.add_argument("--yes", action="store_true",
                        help="ask nothing: read the pose the arm is in now, keep the directions")


def zero_offsets(spec: ArmSpec, present: np.ndarray) -> np.ndarray:
    """(n,) offsets [rad] that make `present` (n,) [rad], read with the file's offsets, read 0.

    A servo reads its angle from centre as offset + direction * joint angle, which the new
    offset takes whole."""
    offsets = np.array([j.servo.offset for j in spec.joints])
    directions = np.array([j.servo.direction for j in spec.joints])
    return offsets + directions * np.asarray(present, dtype=float)


def check_pose(spec: ArmSpec, offsets: np.ndarray, directions) -> None:
    """SetupError for a joint whose limits, with the new offset and direction, would leave the servo's range."""
    for joint, offset, direction in zip(spec.joints, offsets, directions):
        servo = ServoSpec(joint.servo.id, joint.servo.model, float(offset), int(direction))
        try:
            check_travel(joint.limits, servo)
        except ValueError as e:
            raise SetupError(f"joint {joint.name}: in this pose its servo reads {math.degrees(offset):.1f}° from "
                             f"centre, and with that offset {e}; is the joint at its zero (docs/arm-files.md, "
                             "\"Zero pose\")? If it is, the horn is mounted too far round: turn it on the "
                             "spline") from None


def zero_pose_prompt(spec: ArmSpec) -> str:
    """What the user is asked to do first: the zero pose, said exactly for this arm."""
    from armctl.kinematics.arm import Arm

    tool = Arm(spec).fk(np.zeros(len(spec.joints))).tool_position
    where = ", ".join(f"{v:.3f}" for v in tool)
    return (f"Put {spec.name} in its zero pose: every joint at 0, each link frame parallel to the base frame "
            f"(x forward, z up), the tool point at [{where}] m from the base (docs/arm-files.md, \"Zero pose\"). "
            "Press Enter when it is there: ")


def _positive_sense(axis) -> str:
    return (f"counter-clockwise seen from the tip of its axis [{', '.join(f'{a:g}' for a in axis)}] "
            "(base frame, right-hand rule)")


def calibrate(backend, spec: ArmSpec, ask: Ask | None, say: Callable[[str], None] = print) -> list[JointCalibration]:
    """Torque off, read the zero pose, then (with `ask`) each joint's direction; the calibrations.

    backend: a connected DynamixelBackend of `spec`; ask: None asks nothing (--yes). SetupError
    for a pose that would put a joint's limits beyond its servo's range.
    """
    backend.disable()
    say("torque is off: the joints are free to move")
    if ask is not None:
        ask(zero_pose_prompt(spec))
    zero = np.asarray(backend.read().position, dtype=float)
    offsets = zero_offsets(spec, zero)
    directions = [j.servo.direction for j in spec.joints]
    check_pose(spec, offsets, directions)  # before asking for any move
    if ask is not None:
        for i, joint in enumerate(spec.joints):
            directions[i] = _direction(backend, joint, i, zero[i], ask, say)
        check_pose(spec, offsets, directions)  # asymmetric limits map elsewhere when mirrored
    return [JointCalibration(j.name, j.servo.offset, float(o), j.servo.direction, d)
            for j, o, d in zip(spec.joints, offsets, directions)]


def _direction(backend, joint, i: int, zero: float, ask: Ask, say: Callable[[str], None]) -> int:
    """The direction from the servo's sense of a move the user makes in the joint's positive sense."""
    for _ in range(TRIES):
        ask(f"Move {joint.name} a little (10° or so) in its positive sense, {_positive_sense(joint.axis)}; "
            "press Enter: ")
        moved = float(backend.read().position[i]) - zero  # in the file's sense: servo sense times direction
        if abs(moved) >= MIN_MOVE:
            return joint.servo.direction * (1 if moved > 0 else -1)
        say(f"{joint.name} moved {math.degrees(moved):.1f}°, less than {math.degrees(MIN_MOVE):g}°; once more")
    say(f"{joint.name}: no move seen; its direction stays {joint.servo.direction}")
    return joint.servo.direction


def calibrated_text(path: Path, calibrations: list[JointCalibration]) -> str:
    """The arm file at `path` with the calibrated offsets and directions, every other byte kept."""
    source = _source(path)
    units = file_units(source)
    decimals = _DECIMALS[units]

    def shown(offset: float) -> str:
        value = round(offset / UNITS[units].radians, decimals)
        return f"{value + 0.0:.{decimals}f}".rstrip("0").rstrip(".")  # + 0.0: no "-0"

    changes = {}
    for c in calibrations:
        change = {"offset": shown(c.offset)}
        if c.direction != c.old_direction:
            change["direction"] = str(c.direction)
        changes[c.name] = change
    return rewrite_servos(source, str(path), changes)


def _source(path: Path) -> str:
    with open(path, encoding="utf-8", newline="") as f:  # newline="": CRLF files stay CRLF
        return f.read()


def file_units(source: str) -> str:
    """The `units` of an arm file's text that `load_arm` accepted: "deg" or "rad"."""
    return yaml.safe_load(source)["units"]


def describe(calibrations: list[JointCalibration], units: str) -> str:
    """Old and new offsets (in the file's units) and directions, a line per joint."""
    unit = UNITS[units]
    width = max(len("joint"), *(len(c.name) for c in calibrations))
    lines = [f"{'joint':<{width}}  {'old offset':>12}  {'new offset':>12}  direction"]
    for c in calibrations:
        turn = f"{c.old_direction:+d}" + ("" if c.direction == c.old_direction else f" -> {c.direction:+d}")
        lines.append(f"{c.name:<{width}}  {c.old_offset / unit.radians:12.3f}  {c.offset / unit.radians:12.3f}  "
                     f"{turn}")
    return "\n".join(lines)


def run(args) -> int:
    from armctl.hardware.dynamixel.backend import DynamixelBackend

    setup_logging()
    try:
        path = find_arm(args.arm)
        spec = load_arm(path)
        check_output_path("--out", args.out)
        if args.baud is not None:
            check_baud_rate(args.baud, [MODELS_BY_NAME[j.servo.model] for j in spec.joints])
        if Path(args.out).resolve() == path.resolve():
            raise InputError(f"--out {args.out}: is the arm file itself; write a new file, review it, then use it")
    except ArmctlError as e:
        return report(e)
    backend = DynamixelBackend(spec, args.port, baudrate=args.baud)
    try:
        backend.connect()
        calibrations = calibrate(backend, spec, None if args.yes else input)
    except SetupError as e:
        backend.close()
        return report(e)
    except (ArmctlError, EOFError, KeyboardInterrupt) as e:
        backend.close()
        if isinstance(e, ArmctlError):
            report(e)
        print("armctl calibrate: stopped; nothing was written, torque is off", file=sys.stderr)
        return EXIT_FAULT
    backend.close()
    units = file_units(_source(path))
    try:
        text = calibrated_text(path, calibrations)
        Path(args.out).write_text(text, encoding="utf-8", newline="")
        load_arm(args.out)  # the copy is a valid arm file (a failure here is a bug of the rewrite)
    except ArmctlError as e:
        return report(e)
    except OSError as e:
        print(f"armctl calibrate: cannot write {args.out}: {e.strerror or e}", file=sys.stderr)
        return 2
    print(describe(calibrations, units))
    print(f"wrote {args.out}: {spec.name} with these offsets and directions, every other line as it was; "
          "torque is off")
    return EXIT_OK
