"""The `armctl` command line: a thin layer over the Python API. Only the CLI prints.

One module per subcommand, each defining ``NAME``, ``HELP``, ``add_arguments(parser)`` and
``run(args) -> int`` (the exit code); `common` holds what they share. The CLI may import
every other part of armctl; nothing imports the CLI.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import traceback

from armctl import __version__

COMMANDS = ("run", "plan", "plot", "check", "scan", "read", "torque", "move", "reboot", "emulate", "compile",
            "setup", "calibrate", "record", "serve")


def _command_modules():
    for name in COMMANDS:
        try:
            yield importlib.import_module(f"armctl.cli.{name}")
        except ModuleNotFoundError as e:
            if e.name != f"armctl.cli.{name}":
                raise  # a real missing dependency inside the command: let it show


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="armctl",
        description="Drive a Dynamixel robot arm through orientation waypoints "
        "(slerp planning, closed-form IK, MuJoCo simulation).",
        epilog="exit codes: 0 success; 1 started and then stopped (fault, interruption, lost bus) or the bus "
               "differs from the arm file; 2 bad input or a setup problem found before anything moved; "
               "70 internal error (a bug in armctl)",
    )
    parser.add_argument("--version", action="version", version=f"armctl {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module in _command_modules():
        command = sub.add_parser(module.NAME, help=module.HELP, description=module.HELP)
        module.add_arguments(command)
        command.set_defaults(handler=module.run)
    return parser


def _opengl_setting_usable() -> bool:
    """MuJoCo reads MUJOCO_GL when it is imported and refuses to import at all with a value it does
    not know (or a GL library it cannot load): say so as a setup problem, before anything runs."""
    import os

    if not os.environ.get("MUJOCO_GL"):
        return True
    import importlib

    try:
        importlib.import_module("mujoco")  # for its check of MUJOCO_GL
    except (RuntimeError, ImportError, OSError) as e:
        print(f"armctl: MUJOCO_GL={os.environ['MUJOCO_GL']}: {e}; set it to egl or osmesa (offscreen), glfw "
              "(a window), or unset it; nothing was run", file=sys.stderr)
        return False
    return True


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    if not _opengl_setting_usable():
        return 2
    try:
        return args.handler(args)
    except BrokenPipeError:  # e.g. `armctl plan ... | head`: the reader left; not an error of ours
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:  # Ctrl-C before anything moved (a running arm is stopped by `run`)
        print("armctl: interrupted", file=sys.stderr)
        return 1
    except Exception as error:  # noqa: BLE001 — anything uncaught is our bug, not the user's input
        print(f"armctl: internal error: {type(error).__name__}: {error} (a bug in armctl: please report it "
              "with the traceback below)", file=sys.stderr, flush=True)
        traceback.print_exc()
        from armctl.cli.common import EXIT_INTERNAL
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
