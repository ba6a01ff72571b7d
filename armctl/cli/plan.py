"""`armctl plan WAYPOINTS`: plan only — the timed waypoints, joint ranges and peak speeds."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from armctl.cli import viewing
from armctl.cli.common import (EXIT_BAD_INPUT, EXIT_OK, check_output_path, load_job, report, says_when_compiling,
                               setup_logging)
from armctl.errors import ArmctlError

NAME = "plan"
HELP = "plan a waypoint file without moving anything: timing, joint ranges, peak speeds"


def add_arguments(parser) -> None:
    parser.add_argument("waypoints", metavar="WAYPOINTS", help="waypoint file, or a demo name (e.g. wave)")
    parser.add_argument("--arm", help="arm file or preset (overrides the waypoint file's `arm:`)")
    parser.add_argument("--plot", metavar="PNG", help="draw joint angles and group speeds (needs matplotlib)")
    parser.add_argument("--csv", metavar="FILE", help="write the planned joint angles over time")
    parser.add_argument("-v", "--verbose", action="store_true", help="say what the planner adjusted")
    viewing.add_arguments(parser, logs=False)


def make_plan(args):
    """(Plan, WaypointFile) for the command-line arguments."""
    from armctl.kinematics.arm import Arm
    from armctl.planning.planner import plan

    job, spec = load_job(args.waypoints, args.arm)
    return plan(job, Arm.from_config(spec)), job


def describe(result) -> str:
    """The plan as text: waypoint table, per-joint range and peak speed, total duration."""
    arm = result.arm
    names = arm.joint_names
    width = max(len("waypoint"), *(len(k.name) for k in result.keyframes))
    lines = [f"{'waypoint':<{width}}  {'time [s]':>8}  timed by  " + "  ".join(f"{n:>14}" for n in names)]
    for k in result.keyframes:
        angles = "  ".join(f"{math.degrees(a):13.1f}°" for a in k.angles)
        lines.append(f"{k.name:<{width}}  {k.time:8.3f}  {k.timed_by:<8}  {angles}")
    t, q = result.check_times, result.check_angles
    speed = np.abs(np.diff(q, axis=0)) / np.diff(t)[:, None]
    jw = max(len("joint"), *(len(n) for n in names))
    lines += ["", f"{'joint':<{jw}}  {'min [deg]':>9}  {'max [deg]':>9}  {'limits [deg]':>16}  "
                  f"{'peak [deg/s]':>12}  {'limit [deg/s]':>13}  use"]
    for j, n in enumerate(names):
        peak, limit = speed[:, j].max(initial=0.0), arm.max_velocity[j]
        lines.append(f"{n:<{jw}}  {math.degrees(q[:, j].min()):9.1f}  {math.degrees(q[:, j].max()):9.1f}  "
                     f"{f'[{math.degrees(arm.lower[j]):.0f}, {math.degrees(arm.upper[j]):.0f}]':>16}  "
                     f"{math.degrees(peak):12.1f}  {math.degrees(limit):13.1f}  {100 * peak / limit:3.0f}%")
    lines += ["", f"duration: {result.duration:.3f} s, {len(result.keyframes)} keyframes, "
                  f"interpolation {result.interpolation}"]
    return "\n".join(lines)


def write_csv(result, path: str) -> None:
    """t [s] and every joint angle [rad] at the planner's check samples."""
    header = ",".join(["t", *result.arm.joint_names])
    table = np.column_stack([result.check_times, result.check_angles])
    np.savetxt(path, table, delimiter=",", header=header, comments="", fmt="%.9g")


def write_plot(result, path: str) -> None:
    """Joint angles [deg] and each group's angular speed [deg/s] over time, as a PNG."""
    try:
        import matplotlib
    except ModuleNotFoundError:
        raise ArmctlError("--plot needs matplotlib: pip install 'armctl[plot]'") from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t, q = result.check_times, result.check_angles
    fig, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(9, 6))
    for j, name in enumerate(result.arm.joint_names):
        top.plot(t, np.degrees(q[:, j]), label=name)
    top.set_ylabel("joint angle [deg]")
    top.legend(loc="best", fontsize="small")
    for name, path_ in result.paths.items():
        sample = path_.evaluate(t, clamp=True)
        rate = getattr(sample, "angular_velocity", None)
        speed = np.linalg.norm(rate, axis=-1) if rate is not None else np.abs(sample.velocity)
        bottom.plot(t, np.degrees(speed), label=name)
    for k in result.keyframes:
        for axis in (top, bottom):
            axis.axvline(k.time, color="0.85", lw=0.8, zorder=0)
    bottom.set_ylabel("group angular speed [deg/s]")
    bottom.set_xlabel("time [s]")
    bottom.legend(loc="best", fontsize="small")
    fig.suptitle(f"{Path(path).stem}: {result.arm.spec.name}, {result.interpolation}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


@says_when_compiling
def run(args) -> int:
    setup_logging(args.verbose)
    viewing.use_offscreen_gl(args)
    try:
        check_output_path("--csv", args.csv)
        check_output_path("--plot", args.plot)
        viewing.check(args)
        result, job = make_plan(args)
        print(describe(result))
        for path, write in ((args.csv, write_csv), (args.plot, write_plot)):
            if path:
                try:
                    write(result, path)
                except OSError as e:
                    print(f"armctl: cannot write {path}: {e.strerror or e}", file=sys.stderr)
                    return EXIT_BAD_INPUT
                print(f"wrote {path}")
        try:
            viewing.show_plan(args, result, result.arm.spec, job)
        except OSError as e:
            print(f"armctl: cannot write the recording or video: {e.strerror or e}", file=sys.stderr)
            return EXIT_BAD_INPUT
    except ArmctlError as e:
        return report(e)
    return EXIT_OK
