"""What the subcommands share: finding and loading the files, and turning errors into exit codes."""

from __future__ import annotations

import functools
import logging
import os
import sys
from pathlib import Path

from armctl.config.arm_file import find_arm, load_arm
from armctl.config.waypoints import WaypointFile, load_waypoints
from armctl.config.yaml_reader import UnreadableFile
from armctl.resources import data_dir
from armctl.errors import ArmctlError, ConfigError, ConfigProblem, HardwareError, InputError, SetupError

EXIT_OK, EXIT_FAULT, EXIT_BAD_INPUT = 0, 1, 2
EXIT_INTERNAL = 70  # EX_SOFTWARE (sysexits.h): an uncaught exception, a bug in armctl
DEMO_SUFFIX = ".yaml"


def demos_dir() -> Path:
    """The packaged demo waypoint files (configs/waypoints in the repository)."""
    return data_dir("configs") / "waypoints"


def find_waypoints(name_or_path: str) -> Path:
    """A waypoint file path, or the name of a packaged demo ("wave") -> its path."""
    given = Path(name_or_path)
    if given.exists() or given.suffix in (".yaml", ".yml") or len(given.parts) > 1:
        return given
    demo = demos_dir() / f"{name_or_path}{DEMO_SUFFIX}"
    if demo.is_file():
        return demo
    demos = ", ".join(sorted(p.stem for p in demos_dir().glob(f"*{DEMO_SUFFIX}")))
    raise ConfigError(ConfigProblem(name_or_path, None, "", f"no such waypoint file or demo (demos: {demos})"))


def load_job(waypoints: str, arm_override: str | None):
    """(WaypointFile, ArmSpec) for a command line: the waypoint file names its arm; --arm overrides."""
    job: WaypointFile = load_waypoints(find_waypoints(waypoints))
    arm_name = arm_override or job.arm
    if arm_name is None:
        raise ConfigError(ConfigProblem(str(job.path), job.arm_line, "arm",
                                        "the file names no arm; add `arm: <file or preset>` or pass --arm"))
    try:
        return job, load_arm(find_arm(arm_name))
    except UnreadableFile as e:  # the file's `arm:` line named it: say so there
        if arm_override:
            raise
        problem = e.problems[0]
        raise ConfigError(ConfigProblem(str(job.path), job.arm_line, "arm",
                                        f"{problem.file}: {problem.message}")) from None


def load_arm_option(arm: str):
    """The ArmSpec an `--arm` option names (a file or a preset); ConfigError otherwise."""
    return load_arm(find_arm(arm))


def add_bus_arguments(parser, *, port_required: bool = True, arm_required: bool = True) -> None:
    """--arm, --port, --baud of the commands that talk to an arm's servos as they are."""
    parser.add_argument("--arm", required=arm_required, help="arm file or preset")
    parser.add_argument("--port", required=port_required, metavar="DEV",
                        help="serial port of the Dynamixel bus, e.g. /dev/ttyUSB0"
                             + ("" if port_required else " (default: the simulation)"))
    parser.add_argument("--baud", type=int, metavar="N", help="bus baud rate (default: the arm file's)")


def arm_servos(args):
    """The servos of `--arm` on `--port` at `--baud` (an `ArmServos`, opened by `with`); ConfigError
    for an arm file that cannot be read."""
    from armctl.hardware.dynamixel.servos import ArmServos  # the SDK loads for the bus commands only

    return ArmServos(load_arm_option(args.arm), args.port, baudrate=args.baud)


def check_output_path(option: str, path: str | None) -> None:
    """InputError unless `path` (an output file of `option`) can be written: checked before any work."""
    if path is None:
        return
    target = Path(path)
    folder = target.parent if str(target.parent) else Path(".")
    if target.is_dir():
        raise InputError(f"{option} {path}: is a folder; give a file name")
    if not folder.is_dir():
        raise InputError(f"{option} {path}: the folder {folder} does not exist")
    if not os.access(folder, os.W_OK) or (target.exists() and not os.access(target, os.W_OK)):
        raise InputError(f"{option} {path}: not writable (permission denied)")


def says_when_compiling(command):
    """A command's `run` that says on stderr when it has to compile the kinematics kernels, and
    how long that took (a first job after an install that could not compile them ahead)."""

    @functools.wraps(command)
    def run(args) -> int:
        from armctl.kinematics.compiled import compile_notice  # numba loads for the commands that solve IK

        with compile_notice(lambda line: print(f"armctl: {line}", file=sys.stderr, flush=True)):
            return command(args)

    return run


class _LowerCaseLevels(logging.Formatter):
    """'armctl: warning: ...', 'armctl: error: ...': the level as people write it."""

    def formatMessage(self, record: logging.LogRecord) -> str:
        return self._style._fmt % {**record.__dict__, "levelname": record.levelname.lower()}


def setup_logging(verbose: bool = False) -> None:
    """Library warnings (e.g. a quaternion normalised) go to stderr as `armctl: warning: ...`."""
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(_LowerCaseLevels("armctl: %(levelname)s: %(message)s"))
    root = logging.getLogger("armctl")
    root.handlers[:] = [handler]
    root.setLevel(logging.INFO if verbose else logging.WARNING)
    root.propagate = False


def report(error: BaseException) -> int:
    """Print an error for people; its exit code (2 bad input or a setup problem, 1 fault)."""
    if isinstance(error, SetupError):
        print(f"armctl: {error}; nothing was moved", file=sys.stderr)
        return EXIT_BAD_INPUT
    if isinstance(error, HardwareError):
        print(f"armctl: fault: {error}", file=sys.stderr)
        return EXIT_FAULT
    if isinstance(error, ArmctlError):
        print(f"{error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    raise error
