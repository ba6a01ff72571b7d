"""The options of `run` and `plan` that record and show what the arm did: the option group
"recording and viewing", their checks before any work, the sinks they ask for, and what is
written once the motion is over (`armctl.views`)."""

from __future__ import annotations

import math
import os
import re
import sys
from pathlib import Path

from armctl.cli.common import check_output_path
from armctl.errors import InputError, SetupError

RERUN_URL = re.compile(r"^rerun(\+https?)?://\S+$")


def add_arguments(parser, *, logs: bool) -> None:
    """The group; `logs`: also --log (a command that executes a motion through control.loop.run)."""
    group = parser.add_argument_group("recording and viewing (`pip install 'armctl[viz]'` for all but .csv)")
    if logs:
        group.add_argument("--log", action="append", default=[], metavar="FILE",
                           help="run log, the format from the extension: .csv (t, <joint>_cmd, <joint>_meas "
                                "[rad]) or .mcap (ROS 2 messages: Foxglove, ros2 bag); repeatable")
    group.add_argument("--rerun", action="store_true", help="show it in a Rerun viewer started here (needs a display)")
    group.add_argument("--rerun-save", metavar="FILE.rrd", help="save a Rerun recording (no display needed)")
    group.add_argument("--rerun-connect", metavar="URL",
                       help="send it to a running Rerun viewer, e.g. rerun+http://127.0.0.1:9876/proxy")
    group.add_argument("--video", metavar="FILE.mp4", help="render an MP4 video after the motion (simulation)")
    group.add_argument("--fps", type=float, default=30.0, metavar="N", help="video frames per second (default 30)")


def use_offscreen_gl(args) -> None:
    """MUJOCO_GL=egl for --video (and --snapshot) unless set: MuJoCo reads it once, when imported."""
    if (args.video or getattr(args, "snapshot", None)) and "MUJOCO_GL" not in os.environ \
            and "mujoco" not in sys.modules:
        os.environ["MUJOCO_GL"] = "egl"


def check(args, *, simulation: bool = True) -> None:
    """InputError or SetupError (with the fix) for any of the group's options; before any work."""
    from armctl.views.extras import require
    from armctl.views.sinks import check_log_path

    for path in getattr(args, "log", []):
        check_output_path("--log", path)
        check_log_path("--log", path)
    if args.rerun or args.rerun_save or args.rerun_connect:
        require("--rerun" if args.rerun else "--rerun-save" if args.rerun_save else "--rerun-connect", "rerun")
    if args.rerun_save:
        check_output_path("--rerun-save", args.rerun_save)
        if Path(args.rerun_save).suffix != ".rrd":
            raise InputError(f"--rerun-save {args.rerun_save}: expected a file ending in .rrd")
    if args.rerun_connect and not RERUN_URL.match(args.rerun_connect):
        raise InputError(f"--rerun-connect {args.rerun_connect}: expected the viewer's gRPC URL, e.g. "
                         "rerun+http://127.0.0.1:9876/proxy")
    if args.rerun:
        from armctl.scene.rendering import display_available

        if not display_available():
            raise SetupError("--rerun starts a viewer and needs a display (no DISPLAY or WAYLAND_DISPLAY is set); "
                             "save a recording with --rerun-save FILE.rrd, or send it to a viewer elsewhere with "
                             "--rerun-connect URL")
    if not (math.isfinite(args.fps) and 0 < args.fps <= 240):
        raise InputError(f"--fps {args.fps:g}: expected a number of frames a second, above 0 and at most 240")
    if args.video:
        if not simulation:
            raise InputError(f"--video {args.video}: renders the simulation only; on servos record with "
                             "--log FILE.mcap or --rerun-save FILE.rrd")
        check_output_path("--video", args.video)
        if Path(args.video).suffix.lower() != ".mp4":
            raise InputError(f"--video {args.video}: expected a file ending in .mp4")
        require(f"--video {args.video}", "av")
        from armctl.scene.rendering import check_offscreen_rendering

        check_offscreen_rendering()  # before the motion, not after it


def obstacles(job, spec) -> tuple:
    """The declared obstacles of the arm file and the waypoint file (what the planner checked); job
    None: a motion without a waypoint file (`armctl move`)."""
    return tuple(spec.obstacles) + (tuple(job.obstacles) if job is not None else ())


def run_sinks(args, spec, job) -> list:
    """The sinks of `control.loop.run` the options ask for: logs, Rerun, the video's recorder."""
    from armctl import __version__
    from armctl.views.sinks import log_sinks

    sinks = log_sinks(args.log, spec, __version__)
    if args.rerun or args.rerun_save or args.rerun_connect:
        from armctl.views.rerun_recording import RerunRecording

        sinks.append(RerunRecording(spec, obstacles(job, spec), save=args.rerun_save, spawn=args.rerun,
                                    connect=args.rerun_connect))
    if args.video:
        from armctl.views.video import StateRecorder

        sinks.append(StateRecorder(args.video))
    return sinks


def after_run(args, sinks, spec, job) -> None:
    """Once the motion is over (completed or stopped): say what was written, render the video.
    SetupError or OSError from the video, OSError for a Rerun recording that did not get through."""
    from armctl.views.video import StateRecorder, render_video

    for sink in sinks:
        if getattr(sink, "error", ""):
            raise OSError(f"the Rerun recording to {sink.where} did not get through: {sink.error}")
        if isinstance(sink, StateRecorder):
            if sink.cycles >= 2:
                frames = render_video(spec, sink.clock, sink.angles, sink.path, obstacles=obstacles(job, spec),
                                      fps=args.fps)
                print(f"wrote {sink.path} ({frames} frames at {args.fps:g} fps)")
        elif sink.path is not None:
            print(f"wrote {sink.path} ({sink.cycles} cycles)")
        else:
            print(f"sent {sink.cycles} cycles to {sink.where}")


def show_plan(args, planned, spec, job) -> None:
    """`plan`'s Rerun recording and video of the planned motion (no backend)."""
    if args.rerun or args.rerun_save or args.rerun_connect:
        from armctl.views.rerun_recording import ViewerUnreachable, record_plan

        try:
            samples = record_plan(planned, spec, obstacles(job, spec), save=args.rerun_save, spawn=args.rerun,
                                  connect=args.rerun_connect)
        except ViewerUnreachable as e:
            raise SetupError(f"the Rerun recording did not get through: {e}; start a viewer (`rerun`) there, or "
                             "save the recording with --rerun-save FILE.rrd") from e
        print(f"{'wrote ' + args.rerun_save if args.rerun_save else 'sent'} ({samples} samples)"
              + (f" to {args.rerun_connect}" if args.rerun_connect else ""))
    if args.video:
        from armctl.views.video import frame_times, render_video

        times = frame_times(planned.duration, args.fps)
        frames = render_video(spec, times, planned.joint_angles(times), args.video, obstacles=obstacles(job, spec),
                              fps=args.fps)
        print(f"wrote {args.video} ({frames} frames at {args.fps:g} fps)")
