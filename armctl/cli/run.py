"""`armctl run WAYPOINTS`: plan, then execute in simulation (default) or on servos (--port).

`execute` is the one path from a plan to a moved arm (backend, signals, the present pose, the
control loop with its safe stop and torque policy, the summary, the log), shared with `armctl move`.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys

import numpy as np

from armctl.cli import viewing
from armctl.cli.remote import ShownProgress, add_endpoint_arguments, endpoints, print_line
from armctl.cli.common import (EXIT_BAD_INPUT, EXIT_FAULT, EXIT_OK, check_output_path, find_waypoints, load_job,
                               report, says_when_compiling, setup_logging)
from armctl.dynamixel.baud import check_baud_rate
from armctl.dynamixel.table import model_named
from armctl.control.signals import stop_on_signals
from armctl.errors import ArmctlError, HardwareError, InputError, SetupError

MAX_SIM_RATE = 1000.0  # [Hz] the simulation's control rate at most (its physics step is 1 ms or finer)

NAME = "run"
HELP = "plan and execute a waypoint file: in MuJoCo simulation by default, on Dynamixel servos with --port"


def add_arguments(parser) -> None:
    parser.add_argument("waypoints", metavar="WAYPOINTS", help="waypoint file, or a demo name (e.g. wave)")
    parser.add_argument("--arm", help="arm file or preset (overrides the waypoint file's `arm:`)")
    parser.add_argument("--hold", action="store_true", help="keep torque on at the end (default: torque off)")
    parser.add_argument("--end-pose", metavar="NAME", help="after the last waypoint go to this pose of the arm file "
                                                           "(e.g. rest), then apply the torque policy")
    add_execution_arguments(parser)
    served = parser.add_argument_group("a served arm (`armctl serve`; docs/remote.md)")
    served.add_argument("--remote", metavar="NAME", help="run it on the arm served as NAME; progress and exit "
                                                         "code as here")
    served.add_argument("--detach", action="store_true", help="with --remote: the run goes on when this client "
                                                              "leaves (by default the served arm stops then)")
    add_endpoint_arguments(served)


def add_execution_arguments(parser) -> None:
    """The options of every command that moves the arm through the control loop (`run`, `move`)."""
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--sim", action="store_true", help="run in MuJoCo simulation (the default)")
    where.add_argument("--port", metavar="DEV", help="serial port of the Dynamixel bus, e.g. /dev/ttyUSB0")
    parser.add_argument("--baud", type=int, metavar="N", help="bus baud rate (default: the arm file's)")
    parser.add_argument("--rate", type=float, default=100.0, metavar="HZ", help="control rate (default 100)")
    parser.add_argument("--realtime", action="store_true", help="pace the simulation to the wall clock")
    parser.add_argument("--viewer", action="store_true", help="show the MuJoCo viewer (needs a display)")
    parser.add_argument("--snapshot", metavar="PNG", help="render the final pose offscreen (simulation)")
    parser.add_argument("--speed", type=float, default=1.0, metavar="F",
                        help="0 < F <= 1: every segment takes 1/F as long (default 1; try 0.25 on a new arm)")
    parser.add_argument("--tracking-error", type=float, default=15.0, metavar="DEG",
                        help="fault when |command - measured| of a joint stays above this (default 15)")
    parser.add_argument("--tracking-time", type=float, default=0.2, metavar="S",
                        help="... for longer than this many seconds (default 0.2)")
    rehearse = parser.add_argument_group("rehearsing faults in simulation")
    rehearse.add_argument("--sim-weak-joint", action="append", default=[], metavar="JOINT=NM",
                          help="the joint's servo gives at most NM newton-metres (repeatable)")
    rehearse.add_argument("--sim-block-joint", action="append", default=[], metavar="JOINT=LO:HI",
                          help="an obstacle stops the joint outside [LO, HI] degrees (repeatable)")
    parser.add_argument("-v", "--verbose", action="store_true", help="say what the planner adjusted")
    viewing.add_arguments(parser, logs=True)


def make_backend(args, spec, torque_off: bool):
    """The backend the arguments ask for (torque off at close, or kept on); nothing is connected yet."""
    if args.port:
        from armctl.hardware.dynamixel.backend import DynamixelBackend

        return DynamixelBackend(spec, args.port, baudrate=args.baud, hold_on_close=not torque_off)
    from armctl.hardware.mujoco.backend import MujocoBackend

    return MujocoBackend(spec, realtime=args.realtime, viewer=args.viewer)


def check_options(args) -> None:
    """InputError naming the option, in the user's units, for any option out of range; before any work."""
    if not (math.isfinite(args.rate) and args.rate > 0):
        raise InputError(f"--rate {args.rate:g}: expected a positive number of Hz")
    if not (math.isfinite(args.speed) and 0 < args.speed <= 1):
        raise InputError(f"--speed {args.speed:g}: expected a fraction 0 < F <= 1 (0.5: every segment twice as long)")
    if not args.port and args.rate > MAX_SIM_RATE:
        raise InputError(f"--rate {args.rate:g}: the simulation runs at most {MAX_SIM_RATE:g} Hz")
    for option, value, unit in (("--tracking-error", args.tracking_error, "degrees"),
                                ("--tracking-time", args.tracking_time, "seconds")):
        if not (math.isfinite(value) and value >= 0):
            raise InputError(f"{option} {value:g}: expected a number of {unit}, 0 or more")
    check_output_path("--snapshot", args.snapshot)
    viewing.check(args, simulation=not args.port)
    from armctl.scene.rendering import check_offscreen_rendering, display_available

    if args.viewer and not args.port and sys.platform.startswith("linux") and not display_available():
        raise SetupError("--viewer needs a display (no DISPLAY or WAYLAND_DISPLAY is set); run without "
                         "--viewer, or use --snapshot")
    if args.snapshot:
        check_offscreen_rendering()  # before the run, not after it


def check_bus_rate(args, spec) -> None:
    """InputError for a --baud the servos lack, or a --rate more than the bytes of a cycle allow at the baud."""
    from armctl.hardware.dynamixel.backend import cycle_bytes, max_cycle_rate

    models = [model_named(j.servo.model) for j in spec.joints]
    baud = args.baud if args.baud is not None else spec.bus.baudrate
    if args.baud is not None:
        check_baud_rate(args.baud, models)
    limit = max_cycle_rate(models, baud)
    if args.rate > limit:
        raise InputError(f"--rate {args.rate:g}: at {baud} baud a cycle's {cycle_bytes(models)} bytes leave room for "
                         f"at most {math.floor(limit)} Hz; lower --rate or raise the bus's baud rate")


def _rehearsed_faults(args, joint_names) -> list[tuple[str, str, tuple[float, ...]]]:
    """[(kind, joint, values)] from --sim-weak-joint / --sim-block-joint; ArmctlError if malformed."""
    faults = []
    for kind, given, count in (("weak", args.sim_weak_joint, 1), ("block", args.sim_block_joint, 2)):
        for item in given:
            joint, _, values = item.partition("=")
            try:
                numbers = tuple(float(v) for v in values.split(":"))
            except ValueError:
                numbers = ()
            if joint not in joint_names or len(numbers) != count or not all(map(math.isfinite, numbers)):
                form = "JOINT=NM" if kind == "weak" else "JOINT=LO:HI (degrees)"
                raise ArmctlError(f"--sim-{kind}-joint {item}: expected {form} with JOINT one of "
                                  f"{', '.join(joint_names)}")
            if kind == "block" and not numbers[0] < numbers[1]:
                raise ArmctlError(f"--sim-block-joint {item}: LO must be below HI, got {numbers[0]:g}° and "
                                  f"{numbers[1]:g}°")
            if kind == "weak" and not numbers[0] >= 0:
                raise ArmctlError(f"--sim-weak-joint {item}: expected a torque of 0 N m or more")
            faults.append((kind, joint, numbers))
    return faults


def _apply_faults(backend, faults) -> None:
    for kind, joint, values in faults:
        if kind == "weak":
            backend.set_force_limit(joint, values[0])
        else:
            backend.block_joint(joint, math.radians(values[0]), math.radians(values[1]))


def run(args) -> int:
    if args.remote is None:
        if args.detach:
            print("armctl: --detach goes with --remote NAME", file=sys.stderr)
            return EXIT_BAD_INPUT
        return run_here(args)
    setup_logging(args.verbose)
    return run_remote(args)


# run's options that belong to the machine the arm is on: (attribute, option)
LOCAL_ONLY = (("port", "--port"), ("baud", "--baud"), ("sim", "--sim"), ("realtime", "--realtime"),
              ("viewer", "--viewer"), ("snapshot", "--snapshot"), ("sim_weak_joint", "--sim-weak-joint"),
              ("sim_block_joint", "--sim-block-joint"), ("log", "--log"), ("rerun", "--rerun"),
              ("rerun_save", "--rerun-save"), ("rerun_connect", "--rerun-connect"), ("video", "--video"),
              ("arm", "--arm"))
SENT = ("speed", "hold", "end_pose", "tracking_error", "tracking_time")  # the options a served run is told


def run_remote(args) -> int:
    """`armctl run FILE --remote NAME`: the served arm runs the file; what it prints is printed here
    (its progress shown as a local run shows it), the exit code is the run's. Options left at their
    defaults are not sent. Ctrl-C stops the served run safely (a second one leaves: the served arm
    stops as its client went, unless --detach)."""
    from armctl.remote.client import RemoteArm

    parser = argparse.ArgumentParser(add_help=False)
    add_arguments(parser)
    try:
        for attribute, option in LOCAL_ONLY:
            if getattr(args, attribute):
                raise InputError(f"{option} with --remote: the served arm is the arm, with its own bus; run "
                                 "without it (the file's `arm:` is checked against the served arm)")
        if args.rate != parser.get_default("rate"):
            raise InputError(f"--rate with --remote: the served arm runs at the rate of its `armctl serve --rate` "
                             f"(default {parser.get_default('rate'):g} Hz)")
        check_options(args)
        path = find_waypoints(args.waypoints)
        _readable(path)
        options = {k: getattr(args, k) for k in SENT if getattr(args, k) != parser.get_default(k)}
        with RemoteArm(args.remote, endpoints(args)) as arm:
            result = arm.run(path, detach=args.detach, on_output=print_line, on_progress=ShownProgress(), **options)
    except ArmctlError as e:
        return report(e)
    if result.end == "detached":
        print(f"run {result.run} on {args.remote} accepted, detached: it goes on without this client "
              f"(armctl/{args.remote}/events follows it; a put on armctl/{args.remote}/stop stops it)")
    return result.exit_code


@says_when_compiling
def run_here(args) -> int:
    setup_logging(args.verbose)
    viewing.use_offscreen_gl(args)  # before MuJoCo is imported (planning imports it)
    try:  # the files and the plan are refused here, before a backend exists
        check_options(args)
        job, spec = load_job(args.waypoints, args.arm)
        job, arm, planned = planned_job(args, job, spec)
    except (ArmctlError, ValueError) as e:
        return report(e) if isinstance(e, ArmctlError) else report(ArmctlError(f"armctl: {e}"))
    return execute(args, spec, arm, lead_in(job, arm, planned, args.speed), job.path.name,
                   torque_off=spec.torque_off_on_exit and not args.hold, job=job)


def _readable(path) -> None:
    """UnreadableFile, as a local run says it, for a waypoint file that cannot be read here; one that
    can but is not valid goes to the served arm, which refuses it as `armctl plan` would."""
    from armctl.config.waypoints import load_waypoints
    from armctl.config.yaml_reader import UnreadableFile

    try:
        load_waypoints(path)
    except UnreadableFile:
        raise
    except ArmctlError:
        pass


def planned_job(args, job, spec):
    """(WaypointFile with --end-pose's waypoint appended, Arm, Plan) of a loaded file for `spec`;
    ArmctlError (or ValueError) for what the planner refuses, before anything moves."""
    from armctl.kinematics.arm import Arm
    from armctl.planning.planner import plan

    if args.end_pose:
        job = dataclasses.replace(job, waypoints=(*job.waypoints, pose_waypoint(spec, args.end_pose,
                                                                                len(job.waypoints), "--end-pose")))
    arm = Arm.from_config(spec)
    return job, arm, plan(job, arm)


def lead_in(job, arm, planned, speed: float):
    """`plan_from` of `execute` for a planned file: the plan itself when the arm is at its first
    waypoint, else the file planned again from the present angles (a lead-in move first, said)."""
    from armctl.planning.planner import plan

    def from_present(present: np.ndarray):
        if np.max(np.abs(present - planned.keyframes[0].angles)) <= 1e-6:
            return planned
        lead = plan(job, arm, start=present)  # begin with a move from where the arm is
        print(f"the arm is not at {job.waypoints[0].label}: a {lead.keyframes[1].time / speed:.2f} s move "
              f"from where it is comes first ({lead.duration / speed:.2f} s in all)")
        return lead

    return from_present


def pose_waypoint(spec, name: str, index: int, option: str):
    """A waypoint at the arm file's pose `name` (joints it does not name keep their angle);
    InputError naming the `option` (--end-pose, --pose) and the poses when the arm has none so called."""
    from armctl.config.waypoints import JointPins, Waypoint

    try:
        angles = spec.pose(name)
    except KeyError as e:
        raise InputError(f"{option} {name}: {e.args[0]}") from None
    return Waypoint(index, f"pose {name}", None, joints=JointPins(angles))


def execute(args, spec, arm, plan_from, title: str, *, torque_off: bool, job=None, backend=None, sinks=(),
            progress=None) -> int:
    """Connect the backend `args` ask for, hold the arm where it is (a simulation: at the arm's `home`
    pose), plan with `plan_from(present angles (n,) [rad]) -> Plan` (slowed by --speed), run it through
    the control loop with the sinks the recording options ask for; print the summary. torque_off: the
    torque policy on every exit (False: the arm keeps holding); job: the WaypointFile (its obstacles
    for the views), None for a move. The exit code (a refusal of the plan: 2, the arm not moved).

    For `armctl serve`: backend, a connected backend its caller keeps (used where it is, the loop's
    close of it the caller's to make harmless); sinks, more `RunSink`s; progress, a function of the
    plan's duration [s] giving the progress display (default: `progress_for` on stdout)."""
    from armctl.control.loop import SafetyLimits
    from armctl.control.loop import run as loop_run
    from armctl.control.progress import progress_for

    try:  # everything else that can be refused is refused here, before a backend exists (options: the caller)
        faults = _rehearsed_faults(args, spec.joint_names)
        if faults and args.port:
            raise ArmctlError("--sim-weak-joint and --sim-block-joint rehearse faults in simulation only")
        if args.port:
            check_bus_rate(args, spec)
        limits = SafetyLimits(tracking_error=math.radians(args.tracking_error), tracking_time=args.tracking_time,
                              torque_off_on_exit=torque_off)
        views = viewing.run_sinks(args, spec, job)
    except (ArmctlError, ValueError) as e:
        return report(e) if isinstance(e, ArmctlError) else report(ArmctlError(f"armctl: {e}"))
    kept = backend is not None
    backend = backend if kept else make_backend(args, spec, torque_off)
    with stop_on_signals(escape=lambda: best_effort_torque_off(backend)):
        if not kept and (code := connect(backend)) is not None:
            return code
        try:
            _apply_faults(backend, faults)
            if not args.port and not kept:
                backend.set_positions(home_angles(spec))
            backend.enable()  # hold where the arm is while the plan is made from there: limp, it would sag
            planned = plan_from(np.asarray(backend.read().position, dtype=float))
            if args.speed != 1.0:
                planned = planned.slowed(args.speed)
            shown = (progress or (lambda duration: progress_for(sys.stdout, duration)))(planned.duration)
            summary = loop_run(planned, arm, backend, rate=args.rate, sinks=[*views, *sinks],  # the backend paces itself
                               limits=limits, progress=shown)
        except (Exception, KeyboardInterrupt) as e:  # a fault, an interruption, a refusal, a backend failure
            backend.close()  # already closed by the controller once it ran
            code = _stopped(e, torque_off)
            if getattr(e, "summary", None) is not None:
                _after_run(args, views, spec, job)
            return code
    print(f"{title} on {spec.name} ({'port ' + args.port if args.port else 'simulation'}):")
    print(summary.render())
    if code := _after_run(args, views, spec, job):
        return code
    if args.snapshot:
        try:
            snapshot(spec, planned.keyframes[-1].angles, args.snapshot)
        except HardwareError as e:
            print(f"armctl: fault: the run completed, but the snapshot failed: {e}", file=sys.stderr)
            return EXIT_FAULT
        print(f"wrote {args.snapshot}")
    return EXIT_OK


def connect(backend) -> int | None:
    """Connect `backend`: None, or the exit code of a connection that failed (said; nothing moved)."""
    try:
        backend.connect()
    except SetupError as e:
        return report(e)
    except (Exception, KeyboardInterrupt) as e:  # nothing has moved yet: say so, claim nothing else
        backend.close()
        if isinstance(e, KeyboardInterrupt):
            print(f"armctl: interrupted ({getattr(e, 'reason', 'Ctrl-C')}) while connecting; nothing was moved",
                  file=sys.stderr)
            return EXIT_FAULT
        if not isinstance(e, ArmctlError):
            raise
        report(e)
        print("armctl: the bus differs from the arm file or does not answer; nothing was moved",
              file=sys.stderr)
        return EXIT_FAULT
    return None


def home_angles(spec) -> np.ndarray:
    """(n,) [rad] the arm's `home` pose (joints it does not name at 0)."""
    home = spec.pose("home")
    return np.array([home.get(name, 0.0) for name in spec.joint_names])


def _after_run(args, sinks, spec, job) -> int:
    """What the recording options wrote, and the video rendered; 0, or the exit code of a failed view."""
    try:
        viewing.after_run(args, sinks, spec, job)
    except (SetupError, OSError) as e:
        print(f"armctl: fault: the motion ended, but a view failed: {e}", file=sys.stderr)
        return EXIT_FAULT
    return EXIT_OK


def _stopped(error: BaseException, torque_off: bool) -> int:
    """Say what ended a run that had started, and what became of the torque; its exit code."""
    summary = getattr(error, "summary", None)
    if summary is not None:
        print(summary.render())
    ended = "armctl: "
    if isinstance(error, KeyboardInterrupt):
        ended = f"armctl: interrupted ({getattr(error, 'reason', 'Ctrl-C')}): "
        code = EXIT_FAULT
    else:
        if not isinstance(error, ArmctlError):
            error = HardwareError(f"the backend failed: {type(error).__name__}: {error}")
        code = report(error)
    if summary is None:  # refused before the loop began: nothing moved
        if code == EXIT_FAULT:
            print(f"{ended}nothing was moved", file=sys.stderr)
        return code
    torque = summary.torque or ("held" if not torque_off else "not confirmed off")
    advice = "" if torque in ("off", "held") else "; cut the servo power if the arm must go limp"
    print(f"{ended}motion stopped; torque {torque}{advice}", file=sys.stderr)
    return code


def best_effort_torque_off(backend) -> None:
    """The last resort of a third stop signal: try torque off once, whatever state the bus is in."""
    try:
        backend.disable()
    except BaseException:  # noqa: BLE001 — the process ends right after this, whatever happened
        pass


def snapshot(spec, angles, path: str) -> None:
    """Render the arm at `angles` [rad] to a PNG with an offscreen MuJoCo context."""
    from armctl.hardware.mujoco.backend import MujocoBackend

    with MujocoBackend(spec) as sim:
        sim.set_positions(angles)
        sim.render_png(path)
