"""A served arm from anywhere: `RemoteArm(NAME)`, the Python API under `run/read/scan --remote`.

    with RemoteArm("left") as arm:
        print(arm.state()["state"])
        result = arm.run("configs/waypoints/wave.yaml")   # a path, or a waypoint file's text
        for message in arm.joint_states():                 # sensor_msgs/msg/JointState, decoded
            ...

`run` resolves the file's `arm:` here, as `armctl run` does (a path relative to the file, or a
preset name), and sends the file only when that arm's `name` is the served arm's (or the file
names no arm); the served arm plans it (the reply: accepted, or refused with the lines `armctl
plan` would print, the file named `<remote>`), then `run` follows the run's events until its
end, calling `on_output(stream, line)` for what the run printed and `on_progress(event)` for its
progress, and returns a `RunResult`. While it waits, the client's liveliness token keeps the run
going: if the client disappears the run stops safely, unless it was sent with `detach=True`
(then `run` returns once the run is accepted).
"""

from __future__ import annotations

import contextlib
import json
import queue
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import NamedTuple

from armctl.config.arm_file import find_arm, load_arm
from armctl.config.waypoints import load_waypoints
from armctl.errors import ConfigError, HardwareError, InputError, SetupError
from armctl.remote import names
from armctl.remote.joint_state import joint_state_decoder
from armctl.remote.session import Endpoints, client_endpoints, client_session, zenoh_module

RUN_TIMEOUT = 60.0  # [s] the `run` query waits for its reply (the served arm plans the file first)
STATE_TIMEOUT = 10.0  # [s] for a `state` reply
QUIET = 2.0  # [s] without an event of a run before the client looks whether the served arm is still there
LOOKUP_TIMEOUT = 3.0  # [s] for the liveliness tokens of the served arms
OPTIONS = ("speed", "hold", "end_pose", "tracking_error", "tracking_time")  # what a run may be told
JOINT_STATES_KEPT = 1000  # joint states kept for a `joint_states()` reader that falls behind
TEXT_NAME = "<text>"  # the name of a waypoint file given as text, in the client's own errors
GONE = object()  # put on a run's event queue when the served arm's liveliness token goes


class RunResult(NamedTuple):
    """How a remote run went: its number on the served arm, how it ended ("completed", "fault",
    "stopped", "refused", or "detached" when not followed), the exit code a local run would
    give, and the summary (`RunSummary.as_dict()`; None when refused or detached)."""

    run: int | None
    end: str
    exit_code: int
    summary: dict | None


def served_arms(endpoints: Endpoints = Endpoints(), session=None) -> list[str]:
    """The NAMEs of the arms served through `endpoints` (their liveliness tokens), sorted."""
    own = session is None
    session = session or client_session(client_endpoints(endpoints))
    try:
        found = {names.served_name(str(reply.ok.key_expr))
                 for reply in session.liveliness().get(names.ALL_ARMS, timeout=LOOKUP_TIMEOUT) if reply.ok is not None}
        return sorted(found)
    finally:
        if own:
            session.close()


class RemoteArm:
    """The arm served as `name` (`armctl serve --name NAME`), through `endpoints` (default: connect
    to tcp/127.0.0.1:7447). SetupError naming the endpoints when nothing answers there, or no
    arm is served as `name`; InputError for a `name` that is no ROS 2 name component."""

    def __init__(self, name: str, endpoints: Endpoints = Endpoints(), *, session=None):
        self.name = names.check_name(name)
        self.endpoints = client_endpoints(endpoints)
        self._own = session is None  # a session given (one for several arms) is its giver's to close
        zenoh_module()  # installed, or say so
        try:
            self.session = session or client_session(self.endpoints)
        except SetupError as e:
            raise SetupError(f"no served arm {name} reachable: {e}") from None
        try:
            served = served_arms(session=self.session)
            if name not in served:
                listed = f" (served there: {', '.join(served)})" if served else " (no arm is served there)"
                raise SetupError(f"no served arm {name} reachable through {self.endpoints.tried()}{listed}")
        except BaseException:
            self.close()
            raise

    def close(self) -> None:
        if self._own:
            self.session.close()

    def __enter__(self) -> RemoteArm:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _ask(self, leaf: str, *, payload=None, parameters: str = "", timeout: float) -> dict:
        selector = names.key(self.name, leaf) + (f"?{parameters}" if parameters else "")
        for reply in self.session.get(selector, payload=payload, timeout=timeout):
            if reply.ok is not None:
                return json.loads(reply.ok.payload.to_string())
        raise SetupError(f"the served arm {self.name} did not answer its {leaf} query within {timeout:g} s")

    def state(self) -> dict:
        """The served arm's state: name, arm, joints, position [rad], readings (the fields of a local
        `armctl read`, SI), state ("idle", "running", "fault"), fault, run, backend, rate, units, t."""
        return self._ask(names.STATE, timeout=STATE_TIMEOUT)

    def stop(self, who: str = "") -> None:
        """Stop the run in progress safely now, as Ctrl-C does (`who` named in its reason)."""
        self.session.put(names.key(self.name, names.STOP), who)

    def joint_states(self, timeout: float | None = None) -> Iterator:
        """The served arm's joint states as they come (decoded sensor_msgs/msg/JointState: `.name`,
        `.position` [rad], `.velocity`, `.effort`, `.header.stamp`); ends after `timeout` [s]
        without one (None: never)."""
        decode = joint_state_decoder()
        arrived: queue.Queue = queue.Queue(maxsize=JOINT_STATES_KEPT)

        def keep(sample) -> None:
            with contextlib.suppress(queue.Full):  # a reader that falls behind loses the oldest ones' successors
                arrived.put_nowait(sample.payload.to_bytes())

        subscriber = self.session.declare_subscriber(names.key(self.name, names.JOINT_STATES), keep)
        try:
            while True:
                try:
                    data = arrived.get(timeout=timeout)
                except queue.Empty:
                    return
                yield decode(data)
        finally:
            subscriber.undeclare()

    def run(self, path_or_text: str | Path, *, detach: bool = False,
            on_output: Callable[[str, str], None] | None = None, on_progress: Callable[[dict], None] | None = None,
            **options) -> RunResult:
        """Run a waypoint file (a Path, a str naming an existing file, or the file's text) on the
        served arm; `options`: speed, hold, end_pose, tracking_error, tracking_time (as `armctl run`
        takes them). InputError (nothing sent) when the file's arm is another. A str that names no
        file is taken as the file's text."""
        unknown = sorted(set(options) - set(OPTIONS))
        if unknown:
            raise InputError(f"RemoteArm.run: unknown option(s) {', '.join(unknown)}; expected {', '.join(OPTIONS)}")
        data, where = _file_data(path_or_text)
        self.check_arm(data, where)
        client = uuid.uuid4().hex
        token = None if detach else self.session.liveliness().declare_token(names.client_token(self.name, client))
        events: queue.Queue = queue.Queue()
        subscriber = self.session.declare_subscriber(names.key(self.name, names.EVENTS),
                                                     lambda sample: events.put(sample.payload.to_string()))
        deleted = zenoh_module().SampleKind.DELETE
        watch = self.session.liveliness().declare_subscriber(  # the served arm's token: gone, so is the run
            names.arm_token(self.name), lambda sample: events.put(GONE) if sample.kind == deleted else None)
        try:
            parameters = ";".join(f"{k}={_parameter(v)}" for k, v in
                                  {**{k: v for k, v in options.items() if v is not None}, "client": client,
                                   "detach": detach}.items())
            answer = self._ask(names.RUN, payload=data, parameters=parameters, timeout=RUN_TIMEOUT)
            for stream, line in answer.get("output", []):
                if on_output is not None:
                    on_output(stream, line)
            number = answer.get("run")
            if not answer.get("accepted"):
                return RunResult(number, "refused", int(answer.get("exit_code", 2)), None)
            if detach:
                return RunResult(number, "detached", 0, None)
            return self._follow(number, events, on_output, on_progress)
        finally:
            watch.undeclare()
            subscriber.undeclare()
            if token is not None:
                token.undeclare()

    def _follow(self, number: int, events: queue.Queue, on_output, on_progress) -> RunResult:
        """The run's events until its end. A first Ctrl-C (KeyboardInterrupt) here asks the served arm
        to stop, as Ctrl-C stops a local run, and follows on to the end; a second one leaves (and
        the served arm stops the run as its client went)."""
        interrupted = False
        while True:
            try:
                ended = self._handle_next(number, events, on_output, on_progress)
            except KeyboardInterrupt:
                if interrupted:
                    raise
                interrupted = True
                self.stop("Ctrl-C at the client")
                continue
            if ended is not None:
                return ended

    def _handle_next(self, number: int, events: queue.Queue, on_output, on_progress) -> RunResult | None:
        """Wait for the next event of run `number` and hand it on; the RunResult at its end, else None."""
        try:
            arrived = events.get(timeout=QUIET)
        except queue.Empty:  # quiet for a while (a lead-in being planned): is the arm still there?
            arrived = GONE if self.name not in served_arms(session=self.session) else None
        if arrived is GONE:
            raise HardwareError(f"the served arm {self.name} went away during run {number} (its `armctl serve` "
                                "ended, or its machine cannot be reached): how the run ended is not known here")
        event = json.loads(arrived) if arrived is not None else {}
        if event.get("run") != number:
            return None
        kind = event.get("event")
        if kind == "output" and on_output is not None:
            on_output(event["stream"], event["line"])
        elif kind == "progress" and on_progress is not None:
            on_progress(event)
        elif kind == "end":
            return RunResult(number, event["end"], int(event["exit_code"]), event.get("summary"))
        return None

    def check_arm(self, data: bytes, where: str) -> None:
        """InputError naming both arms unless the waypoint file `data` (from `where`) names no arm, or
        one (resolved here: a path from the file's folder, or a preset) whose name is the served arm's.
        A file that cannot be read here goes as it is: the served arm refuses it with its reasons."""
        try:
            job = load_waypoints(where, data=data)
        except ConfigError:
            return
        if job.arm is None:
            return
        spec = load_arm(find_arm(job.arm))
        served = self.state()["arm"]
        if spec.name != served:
            raise InputError(f"{where}: the file's arm is {spec.name} ({job.arm}), but the arm served as {self.name} "
                             f"is {served}; give a file for {served}, or serve {spec.name}; nothing was sent")


def _file_data(path_or_text: str | Path) -> tuple[bytes, str]:
    """(bytes, the name for errors) of a path or a file's text."""
    if isinstance(path_or_text, Path) or ("\n" not in path_or_text and Path(path_or_text).is_file()):
        path = Path(path_or_text)
        try:
            return path.read_bytes(), str(path)
        except OSError as e:
            raise InputError(f"{path}: cannot read the file: {e.strerror or e}") from None
    return path_or_text.encode(), str(Path.cwd() / TEXT_NAME)


def _parameter(value) -> str:
    """A run option as a Zenoh selector parameter value."""
    if isinstance(value, bool):
        return "true" if value else "false"
    text = str(value)
    if any(c in text for c in ";=&#"):
        raise InputError(f"run option {value!r}: the characters ; = & # cannot be sent")
    return text
