"""`armctl serve --arm ARM (--sim | --port DEV) --name NAME`: keep one arm connected and serve it
over Zenoh under ``armctl/NAME/`` (docs/remote.md): joint states, runs, state, stop, events.

The runs are `armctl run`'s own: the served arm plans a client's file as `armctl run` plans it
(`run.planned_job`; a refusal is the lines and exit code `armctl plan` gives, the file named
`<remote>`) and executes it through `run.execute` on the arm it keeps connected, so limits,
collisions, faults and the torque policy apply unchanged. A served simulation runs in real
time (the arm moves as a real one would, between runs too: an arm left limp sags). Ctrl-C (or
SIGTERM) ends a run safely and the server with it; between runs it ends the server, the arm
file's torque policy applied.
"""

from __future__ import annotations

import argparse
import math
import sys

from armctl.cli import remote, run as run_command
from armctl.cli.common import EXIT_BAD_INPUT, EXIT_OK, load_arm_option, report, says_when_compiling, setup_logging
from armctl.errors import ArmctlError, InputError

NAME = "serve"
HELP = "keep an arm connected and serve it over Zenoh (armctl/NAME/...): run/read/scan --remote are its clients"
REMOTE_FILE = "<remote>"  # a client's waypoint file, as the served arm names it
RUN_OPTIONS = {"speed": "--speed", "hold": "--hold", "end_pose": "--end-pose", "tracking_error": "--tracking-error",
               "tracking_time": "--tracking-time"}  # what a `run` query may say, as `armctl run` options
FLAGS = ("hold",)  # of those, the options without a value


def add_arguments(parser) -> None:
    parser.add_argument("--arm", required=True, help="arm file or preset")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--sim", action="store_true", help="serve the MuJoCo simulation (the default)")
    where.add_argument("--port", metavar="DEV", help="serial port of the Dynamixel bus, e.g. /dev/ttyUSB0")
    parser.add_argument("--baud", type=int, metavar="N", help="bus baud rate (default: the arm file's)")
    parser.add_argument("--rate", type=float, default=100.0, metavar="HZ", help="control rate of the runs (default 100)")
    parser.add_argument("--name", required=True, help="the name it is served as: a ROS 2 name component "
                                                      "(letters, digits, _), e.g. left_arm")
    remote.add_endpoint_arguments(parser.add_argument_group("Zenoh (docs/remote.md)"))


class ServeRunner:
    """The served arm's `remote.server.Runner`: `armctl run`'s planning and `run.execute`."""

    def __init__(self, args, spec):
        self.args, self.spec = args, spec

    def run_args(self, options: dict[str, str]) -> argparse.Namespace:
        """The arguments `armctl run <remote> ...` would have with the query's options on this arm."""
        argv = [REMOTE_FILE, "--rate", repr(self.args.rate)]
        if self.args.port:
            argv += ["--port", self.args.port] + (["--baud", str(self.args.baud)] if self.args.baud else [])
        for key, value in options.items():
            if key not in RUN_OPTIONS:
                raise InputError(f"armctl: run option {key}: unknown; a run may be given "
                                 f"{', '.join(RUN_OPTIONS)}; nothing was moved")
            if key in FLAGS:
                argv += [RUN_OPTIONS[key]] if value.lower() in ("1", "true", "yes") else []
            else:
                argv += [f"{RUN_OPTIONS[key]}={value}"]
        parser = argparse.ArgumentParser(prog="armctl run", add_help=False)
        run_command.add_arguments(parser)
        return parser.parse_args(argv)

    def prepare(self, data: bytes, options: dict[str, str]):
        from armctl.config.waypoints import load_waypoints
        from armctl.remote.relay import collected, lines_to
        from armctl.remote.server import Prepared

        lines, keep = collected()
        with lines_to(keep):
            try:
                args = self.run_args(options)
                run_command.check_options(args)
                job = load_waypoints(REMOTE_FILE, data=data)
                job, arm, planned = run_command.planned_job(args, job, self.spec)
            except SystemExit:  # argparse said why on stderr
                code = EXIT_BAD_INPUT
            except (ArmctlError, ValueError) as e:
                code = report(e) if isinstance(e, ArmctlError) else report(ArmctlError(f"armctl: {e}"))
            else:
                return Prepared(True, EXIT_OK, lines, (args, job, arm, planned))
        return Prepared(False, code, lines)

    def execute(self, prepared, backend, sinks, progress, aside) -> int:
        args, job, arm, planned = prepared
        from_present = run_command.lead_in(job, arm, planned, args.speed)
        return run_command.execute(args, self.spec, arm, lambda present: aside(from_present, present), job.path.name,
                                   torque_off=self.spec.torque_off_on_exit and not args.hold, job=job,
                                   backend=backend, sinks=sinks, progress=progress)


@says_when_compiling
def run(args) -> int:
    from armctl.remote import names
    from armctl.remote.client import served_arms
    from armctl.remote.session import Endpoints, open_session, serve_endpoints

    setup_logging()
    try:
        names.check_name(args.name)
        if not (math.isfinite(args.rate) and args.rate > 0):
            raise InputError(f"--rate {args.rate:g}: expected a positive number of Hz")
        if not args.port and args.rate > run_command.MAX_SIM_RATE:
            raise InputError(f"--rate {args.rate:g}: the simulation runs at most {run_command.MAX_SIM_RATE:g} Hz")
        spec = load_arm_option(args.arm)
        if args.port:
            run_command.check_bus_rate(args, spec)
        chosen = serve_endpoints(Endpoints(tuple(args.connect), tuple(args.listen), args.zenoh_config))
        session = open_session("router", chosen)
    except ArmctlError as e:
        return report(e)
    try:
        if args.name in served_arms(session=session):
            print(f"armctl serve: an arm is already served as {args.name} (through "
                  f"{', '.join(chosen.connect + chosen.listen)}); give another --name, or stop that `armctl serve` "
                  "first; nothing was moved", file=sys.stderr)
            return EXIT_BAD_INPUT
        return _serve(args, spec, session, chosen)
    finally:
        session.close()


def _serve(args, spec, session, chosen) -> int:
    from armctl.control.signals import stop_on_signals
    from armctl.remote.server import ArmServer

    kept = argparse.Namespace(port=args.port, baud=args.baud, realtime=True, viewer=False)
    backend = run_command.make_backend(kept, spec, torque_off=spec.torque_off_on_exit)
    out = sys.stdout

    def say(line: str) -> None:
        print(line, file=out, flush=True)

    with stop_on_signals(escape=lambda: run_command.best_effort_torque_off(backend)):
        if (code := run_command.connect(backend)) is not None:
            return code
        server = None
        try:
            if not args.port:  # a simulated arm stands at its home pose, holding it
                backend.set_positions(run_command.home_angles(spec))
                backend.enable()
            server = ArmServer(session, args.name, spec, backend, ServeRunner(args, spec), say=say, rate=args.rate)
            where = f"listening on {', '.join(chosen.listen)}" if chosen.listen else "listening nowhere"
            if chosen.connect:
                where += f", connected to {', '.join(chosen.connect)}"
            say(f"serving {spec.name} ({backend.label}) as {args.name} on armctl/{args.name}/...; {where}; "
                "Ctrl-C ends it")
            server.serve()
            say(f"armctl serve {args.name}: ended ({server.ended_by}) with the run it stopped")
        except KeyboardInterrupt as e:
            say(f"armctl serve {args.name}: ended ({getattr(e, 'reason', 'Ctrl-C')})")
        except ArmctlError as e:
            return report(e)
        finally:
            if server is not None:
                server.close()
            backend.close()  # the arm file's torque policy
    return EXIT_OK
