"""What the `--remote` forms of `run`, `read` and `scan` (clients of `armctl serve`, docs/remote.md)
share with `serve`: the Zenoh options --connect / --listen ENDPOINT (repeatable) and --zenoh-config
FILE, and how a served run's lines and progress are shown here (as a local run shows them).
"""

from __future__ import annotations

import sys


def add_endpoint_arguments(group) -> None:
    """--connect, --listen, --zenoh-config (docs/remote.md), in `group` (an argument group or a parser)."""
    group.add_argument("--connect", action="append", default=[], metavar="ENDPOINT",
                       help="connect to this Zenoh endpoint, e.g. tcp/192.168.1.7:7447 (repeatable; default "
                            "tcp/127.0.0.1:7447)")
    group.add_argument("--listen", action="append", default=[], metavar="ENDPOINT",
                       help="listen on this Zenoh endpoint, e.g. tcp/0.0.0.0:7447 to be reached from other machines "
                            "(repeatable; nothing listens beyond 127.0.0.1 unless given)")
    group.add_argument("--zenoh-config", metavar="FILE",
                       help="a Zenoh configuration file (JSON5: TLS, user/password authentication, ...)")


def endpoints(args):
    """The armctl.remote.session.Endpoints of the options."""
    from armctl.remote.session import Endpoints

    return Endpoints(tuple(args.connect), tuple(args.listen), args.zenoh_config)


def print_line(stream: str, line: str) -> None:
    """A line a served run printed, printed here to the same stream."""
    print(line, file=sys.stdout if stream == "stdout" else sys.stderr, flush=True)


class ShownProgress:
    """The progress events of a served run shown as a local run shows its progress
    (`control.progress.progress_for` on stdout: a bar on a terminal, lines otherwise)."""

    def __init__(self):
        self.display = None

    def __call__(self, event: dict) -> None:
        from armctl.control.progress import progress_for

        phase = event.get("phase")
        if phase == "start":
            self.display = progress_for(sys.stdout, float(event["duration"]))
            if self.display is not None:
                self.display.start(int(event["cycles"]), float(event["duration"]))
        elif self.display is not None and phase == "update":
            self.display.update(int(event["cycle"]), float(event["t"]))
        elif self.display is not None and phase == "finish":
            self.display.finish(str(event["stopped"]))
            self.display = None


def endpoints_tried(args) -> str:
    from armctl.remote.session import client_endpoints

    return client_endpoints(endpoints(args)).tried()
