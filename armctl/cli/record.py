"""`armctl record OUT.yaml`: teach the arm by moving it; each pose captured becomes a waypoint.

Torque goes off on every joint, or on the `--joints` named (the others hold where they are);
the user moves the arm by hand. Enter captures a pose, `q` + Enter (or the end of input) ends;
or `--every S --for S` captures on a clock. The file written pins every joint's angle at each
pose (`joints:` targets, degrees), so `armctl check` accepts it and `armctl run` replays it on
the branch it was recorded on: auto-timed, or the captured `duration`s with `--every`. Torque
stays off on the joints that were free (said at the end).
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Callable
from datetime import datetime, timezone
from pathlib import Path

from armctl.cli.common import (EXIT_BAD_INPUT, EXIT_FAULT, EXIT_OK, add_bus_arguments, arm_servos,
                               check_output_path, report)
from armctl.config.arm_file import find_arm, presets_dir
from armctl.errors import ArmctlError, InputError

NAME = "record"
HELP = "teach the arm by hand: torque off, capture poses (Enter, or --every S --for S) into a waypoint file"
MOST_POSES = 10_000  # a clocked recording captures at most this many poses
DECIMALS = 4  # [deg] digits kept of each angle: 0.0001°, far below a servo's tick (0.088°)

Pose = dict[str, float]  # joint -> angle [rad]


def add_arguments(parser) -> None:
    parser.add_argument("out", metavar="OUT.yaml", help="the waypoint file to write")
    add_bus_arguments(parser)
    parser.add_argument("--joints", metavar="NAME,...", help="only these joints go limp; the others hold (default: all)")
    parser.add_argument("--every", type=float, metavar="S", help="capture a pose every S seconds (with --for)")
    parser.add_argument("--for", dest="total", type=float, metavar="S", help="... for S seconds in all")


def capture_on_clock(read: Callable[[], Pose], every: float, total: float,
                     say: Callable[[str], None] = print) -> list[Pose]:
    """Poses read at 0, every, 2 every, ... up to `total` [s] on the monotonic clock."""
    count = math.floor(total / every + 1e-9) + 1
    say(f"capturing {count} poses, one every {every:g} s: move the arm now")
    start, poses = time.monotonic(), []
    for k in range(count):
        time.sleep(max(0.0, start + k * every - time.monotonic()))
        poses.append(read())
    return poses


def capture_on_enter(read: Callable[[], Pose], ask: Callable[[str], str],
                     say: Callable[[str], None] = print) -> list[Pose]:
    """A pose each time `ask` returns an empty line; `q` (or EOFError: the input ended) stops."""
    poses = []
    while True:
        try:
            answer = ask(f"pose {len(poses) + 1}: move the arm, then Enter to capture it (q + Enter: done): ")
        except EOFError:
            break
        if answer.strip().lower() == "q":
            break
        poses.append(read())
        say(f"captured pose {len(poses)}")
    return poses


def arm_reference(arm_option: str, out: Path) -> str:
    """What the recorded file's `arm:` says: a preset's name, or the arm file's path from OUT's folder."""
    path = find_arm(arm_option)
    if path.resolve().parent == presets_dir().resolve():
        return path.stem
    return os.path.relpath(path.resolve(), out.resolve().parent)


def waypoint_text(arm: str, poses: list[Pose], every: float | None, header: str) -> str:
    """A waypoint file of `poses` (each joint pinned, in degrees) on `arm`; `every` [s] the duration
    of each segment (None: auto-timed)."""
    lines = [f"# {header}", f"arm: {arm}", "units: deg", "waypoints:"]
    for k, pose in enumerate(poses, start=1):
        pins = ", ".join(f"{name}: {round(math.degrees(angle), DECIMALS) + 0.0:g}" for name, angle in pose.items())
        lines.append(f"  - name: pose-{k}")
        if every is not None and k > 1:
            lines.append(f"    duration: {every:g}")
        lines.append(f"    joints: {{{pins}}}")
    return "\n".join(lines) + "\n"


def _clock(args) -> float | None:
    """--every, checked with --for; None for capturing on Enter."""
    if (args.every is None) != (args.total is None):
        raise InputError("--every and --for go together: capture every S seconds for S seconds")
    if args.every is None:
        return None
    if not (math.isfinite(args.every) and args.every > 0):
        raise InputError(f"--every {args.every:g}: expected a positive number of seconds")
    if not (math.isfinite(args.total) and args.total >= 0):
        raise InputError(f"--for {args.total:g}: expected a number of seconds, 0 or more")
    if args.total / args.every + 1 > MOST_POSES:
        raise InputError(f"--every {args.every:g} --for {args.total:g}: more than {MOST_POSES} poses")
    return args.every


def run(args) -> int:
    try:
        every = _clock(args)
        check_output_path("OUT.yaml", args.out)
        out = Path(args.out)
        if out.resolve() == find_arm(args.arm).resolve():
            raise InputError(f"{args.out}: that is the arm file; give the recording a file of its own")
        joints = [name.strip() for name in args.joints.split(",") if name.strip()] if args.joints else []
        with arm_servos(args) as servos:
            free = servos.select(joints)
            held = [s for s in servos.servos if s not in free]
            servos.torque(held, True)
            servos.torque(free, False)
            limp = ", ".join(s.joint for s in free)
            print(f"torque off on {limp}" + (f"; holding {', '.join(s.joint for s in held)}" if held else ""))

            def read() -> Pose:
                return {joint: reading.position for joint, reading in servos.read().items()}

            if every is None:
                poses = capture_on_enter(read, input)
            else:
                poses = capture_on_clock(read, every, args.total)
    except KeyboardInterrupt:
        print("armctl record: interrupted; nothing was written", file=sys.stderr)
        return EXIT_FAULT
    except ArmctlError as e:
        return report(e)
    if not poses:
        print("armctl record: no pose captured; nothing was written", file=sys.stderr)
        return EXIT_BAD_INPUT
    stamp = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    header = (f"recorded by armctl record from {args.port} on {stamp}: {len(poses)} poses"
              + (f", one every {every:g} s" if every is not None else ""))
    out.write_text(waypoint_text(arm_reference(args.arm, out), poses, every, header))
    print(f"wrote {args.out} ({len(poses)} poses); replay it with: armctl run {args.out} --port {args.port}")
    print(f"torque stays off on {limp}: the arm is limp there" + (" (the others hold)" if held else ""))
    return EXIT_OK
