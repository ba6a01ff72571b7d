"""`armctl plot LOG --out PNG`: commanded vs measured angle per joint of a run log (CSV or MCAP)."""

from __future__ import annotations

import sys

from armctl.cli.common import EXIT_BAD_INPUT, EXIT_OK, check_output_path, report
from armctl.errors import ArmctlError, InputError, SetupError

NAME = "plot"
HELP = "plot a run log (.csv or .mcap): commanded vs measured angle per joint, the tracking error beneath"


def add_arguments(parser) -> None:
    parser.add_argument("log", metavar="LOG", help="run log written by armctl run --log (.csv or .mcap)")
    parser.add_argument("--out", metavar="PNG", help="write the plot to this PNG file")
    parser.add_argument("--show", action="store_true", help="show the plot in a window (needs a display)")


def run(args) -> int:
    from armctl.scene.rendering import display_available
    from armctl.views.extras import require
    from armctl.views.plot import SUFFIXES, plot_log
    from armctl.views.sinks import NEEDS

    try:
        if not args.out and not args.show:
            raise InputError("armctl plot: give --out PNG (a file) or --show (a window)")
        check_output_path("--out", args.out)
        if args.show and not display_available():
            raise SetupError("--show needs a display (no DISPLAY or WAYLAND_DISPLAY is set); write a file with "
                             "--out PNG")
        suffix = args.log.rpartition(".")[2].lower()
        if f".{suffix}" not in SUFFIXES:
            raise InputError(f"{args.log}: expected a run log ending in {' or '.join(SUFFIXES)}")
        require("armctl plot", "matplotlib", *NEEDS[f".{suffix}"])
        try:
            cycles = plot_log(args.log, args.out, show=args.show)
        except OSError as e:
            print(f"armctl: {e.filename or args.log}: {e.strerror or e}", file=sys.stderr)
            return EXIT_BAD_INPUT
    except ArmctlError as e:
        return report(e)
    if args.out:
        print(f"wrote {args.out} ({cycles} cycles)")
    return EXIT_OK
