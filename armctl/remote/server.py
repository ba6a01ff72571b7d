"""The served arm: one arm kept connected, its joint states, state, runs, stops and events on Zenoh.

`ArmServer(session, name, spec, backend, runner)` declares, under ``armctl/NAME/``
(`armctl.remote.names`): the publisher of `joint_states` (CDR, every control cycle of a run
and every IDLE_PERIOD between runs), the queryables `run` and `state`, the subscriber of
`stop`, the publisher of `events` (JSON) and the liveliness token ``armctl/NAME``. `serve()`
then owns the backend in the calling (main) thread until a stop signal or a run ended by one.

A run: the `run` query's payload is a waypoint file's bytes, its parameters the options
(`runner.prepare` reads them). One at a time: a query while another run is being planned or
moves is refused at once. The file is planned in a thread of its own while the arm keeps
publishing (and so is the lead-in from where the arm is, `aside`); the reply says accepted (with the run's number) or refused (the exit code and
the lines `armctl plan` would print); then the main thread executes it through
`runner.execute` — the command line's `run.execute`, so limits, collisions, faults and the
torque policy are those of a local run — with the backend kept connected (`KeptBackend`), a
sink (`ServedRun`) that publishes every cycle's joint state and stops the run when asked, and
a progress display that publishes the progress. What the run prints goes out line by line
on `events`, then its end (completed / fault / stopped / refused, the exit code, the summary).

A `stop` put stops the run safely as Ctrl-C does, at the next cycle. So does the
disappearance of the client that sent the run (its liveliness token
``armctl/NAME/clients/ID``, named by the run's `client` parameter) unless it sent `detach`.
"""

from __future__ import annotations

import itertools
import json
import logging
import math
import queue
import threading
import time
from collections.abc import Callable
from typing import NamedTuple, Protocol

from armctl.control.runlog import STOP_REASONS, Cycle, RunStart, RunSummary
from armctl.control.signals import SIGNAL_NAMES, Interrupted
from armctl.errors import HardwareError
from armctl.hardware.dynamixel.servos import readings_of
from armctl.remote import names
from armctl.remote.joint_state import JointStateEncoder
from armctl.remote.relay import lines_to

logger = logging.getLogger(__name__)

IDLE_PERIOD = 0.05  # [s] between joint states while no run moves the arm (20 Hz; the issue asks >= 10 Hz)
STATUS_PERIOD = 0.5  # [s] between polls of voltage, temperature and hardware errors while idle (Dynamixel)
PROGRESS_PERIOD = 0.1  # [s] wall time between progress events of a run
CLIENT_CHECK_TIMEOUT = 2.0  # [s] to find the liveliness token of a run's client
IDLE, RUNNING, FAULT = "idle", "running", "fault"
STOP_REQUESTED = "stop requested"
ENDS = {"completed": "completed", "fault": "fault", "error": "fault", "interrupted": "stopped"}
assert set(ENDS) == set(STOP_REASONS)


class Prepared(NamedTuple):
    """What `Runner.prepare` made of a run query: accepted or not, the exit code of a refusal, the
    lines printed while preparing ((stream, line) pairs) and the runner's own job for `execute`."""

    accepted: bool
    exit_code: int
    lines: list[tuple[str, str]]
    job: object = None


class Runner(Protocol):
    """How a served arm plans and executes a run (the command line's `serve` gives one)."""

    def prepare(self, data: bytes, options: dict[str, str]) -> Prepared:
        """Plan the waypoint file `data` with `options` (any thread; prints nothing)."""

    def execute(self, job, backend, sinks: list, progress: Callable[[float], object],
                aside: Callable[..., object]) -> int:
        """Execute a prepared job on the kept `backend` with `sinks` and the `progress` display
        factory (the main thread; what it prints is relayed); its exit code. `aside(f, *args)` is
        f(*args) computed in a thread while the arm keeps publishing (a plan made on the way)."""


class KeptBackend:
    """The served arm's backend as a run sees it: all of it but connect and close (the server
    keeps it connected between runs); enable resumes a simulation's real-time pacing, so the
    physics held still while the run was planned is not taken for lateness."""

    def __init__(self, backend):
        self._backend = backend

    def __getattr__(self, name: str):
        return getattr(self._backend, name)

    def connect(self) -> None:
        """Already connected."""

    def close(self) -> None:
        """Kept connected: the run's torque policy has been applied by the loop's safe stop."""

    def __enter__(self) -> KeptBackend:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def enable(self, joints=None) -> None:
        getattr(self._backend, "resume_pacing", lambda: None)()
        self._backend.enable(joints)


class RunInfo(NamedTuple):
    """A run of the served arm: its number (1, 2, ... since the server started), who sent it."""

    number: int
    client: str | None  # the id of the client's liveliness token; None: no client to watch
    detach: bool


class ArmServer:
    """`spec` (the ArmSpec) on the connected `backend`, served as `name` on the Zenoh `session`;
    `runner` plans and executes the runs; `say(line)` prints the server's own lines."""

    def __init__(self, session, name: str, spec, backend, runner: Runner, *, say: Callable[[str], None] = print,
                 rate: float = 100.0):
        import zenoh

        self.session, self.name, self.spec, self.backend, self.runner = session, name, spec, backend, runner
        self.say, self.rate = say, rate
        self._encoder = JointStateEncoder(spec.joint_names)
        self._lock = threading.Lock()
        self._numbers = itertools.count(1)
        self._busy: RunInfo | None = None  # the run being planned or executed
        self._ready: queue.Queue = queue.Queue()  # (RunInfo, job) accepted, for the main thread
        self._stop = threading.Event()
        self._stop_reason = STOP_REQUESTED
        self._clients: set[str] = set()  # the client tokens alive
        self._status, self._fault, self._fault_from_bus = IDLE, None, False
        self._reading, self._status_polled = backend.read(), None  # the last reading, the last servo status
        self._read_at = time.time()
        self._next_status = 0.0
        self.ended_by: str | None = None  # the stop signal that ended a run, and so the server
        self._interrupted: str | None = None  # why a run was interrupted before its loop began
        self._joint_states = session.declare_publisher(
            names.key(name, names.JOINT_STATES), encoding=zenoh.Encoding.APPLICATION_CDR,
            congestion_control=zenoh.CongestionControl.DROP, express=True)
        self._events = session.declare_publisher(  # every event must arrive: a slow client slows them
            names.key(name, names.EVENTS), encoding=zenoh.Encoding.APPLICATION_JSON,
            congestion_control=zenoh.CongestionControl.BLOCK)
        self._declared = [
            self._joint_states, self._events,
            session.declare_queryable(names.key(name, names.RUN), self._guarded(self._on_run)),
            session.declare_queryable(names.key(name, names.STATE), self._guarded(self._on_state)),
            session.declare_subscriber(names.key(name, names.STOP), self._guarded(self._on_stop)),
            session.liveliness().declare_subscriber(names.client_token(name, "*"), self._guarded(self._on_client),
                                                    history=True),
            session.liveliness().declare_token(names.arm_token(name)),
        ]

    # -- the main thread -------------------------------------------------------------------

    def serve(self) -> None:
        """Publish and run until a stop signal (raised here as KeyboardInterrupt) or a run ended by one."""
        while self.ended_by is None:
            try:
                info, job = self._ready.get_nowait()
            except queue.Empty:
                self._idle()
            else:
                self._execute(info, job)

    def _idle(self) -> None:
        backend = self.backend
        try:
            backend.wait_until(backend.now() + IDLE_PERIOD)
            state = backend.read()
            status = None
            if hasattr(backend, "poll_status") and time.monotonic() >= self._next_status:
                self._next_status = time.monotonic() + STATUS_PERIOD
                status = backend.poll_status()
            self._observed(state, getattr(backend, "status", status))
            if self._status == FAULT and self._fault_from_bus:
                self._set_status(IDLE, None)
        except HardwareError as e:
            if self._status != FAULT:
                self.say(f"armctl serve {self.name}: fault: {e}")
            self._set_status(FAULT, str(e), from_bus=True)
            time.sleep(IDLE_PERIOD)

    def aside(self, work: Callable[..., object], *args):
        """work(*args) in a thread while this (main) thread keeps the arm's joint states going, as
        between runs; its result, or its exception. A stop asked for meanwhile is raised here
        (Interrupted), as it would be at the run's first cycle."""
        outcome: queue.Queue = queue.Queue()

        def compute() -> None:
            try:
                outcome.put((True, work(*args)))
            except BaseException as e:  # noqa: BLE001 — handed to the main thread
                outcome.put((False, e))

        threading.Thread(target=compute, daemon=True, name="armctl-serve-aside").start()
        try:
            while True:
                try:
                    done, value = outcome.get_nowait()
                except queue.Empty:
                    reason = self.stop_wanted()
                    if reason is not None:
                        raise Interrupted(reason) from None
                    self._idle()
                    continue
                if done:
                    return value
                raise value
        except KeyboardInterrupt as e:  # before the loop: the run ends with no summary to say why
            self._interrupted = getattr(e, "reason", "Ctrl-C")
            raise

    def _observed(self, state, status=None) -> None:
        """A reading of the arm (a backend JointState; `status`: the servos' last polled status): kept
        for `state`, published on `joint_states`. Cheap: every control cycle of a run comes here."""
        now = time.time()
        self._joint_states.put(self._encoder.encode(now, state))
        with self._lock:
            self._reading, self._read_at = state, now
            if status is not None:
                self._status_polled = status

    def _execute(self, info: RunInfo, job) -> None:
        self._set_status(RUNNING, None)
        self.say(f"armctl serve {self.name}: run {info.number} started")
        sink = ServedRun(self)
        self._interrupted = None
        try:
            with lines_to(lambda stream, line: self._event("output", info, stream=stream, line=line)):
                code = self.runner.execute(job, KeptBackend(self.backend), [sink],
                                           lambda duration: EventProgress(self, info), self.aside)
        except Exception as e:  # noqa: BLE001 — a bug: said to the client and here, the server goes on
            logger.exception("run %d failed", info.number)
            self._event("output", info, stream="stderr", line=f"armctl: internal error: {type(e).__name__}: {e}")
            code = 70
        summary = sink.summary
        interrupted = (summary.reason if summary.stopped == "interrupted" else None) if summary else self._interrupted
        end = ENDS[summary.stopped] if summary is not None else "refused" if code == 2 else \
            "stopped" if interrupted else "fault"
        self._event("end", info, end=end, exit_code=code, summary=summary.as_dict() if summary else None)
        if interrupted in SIGNAL_NAMES.values():
            self.ended_by = interrupted  # Ctrl-C (or a kill) at the server: the run and the server end
        self._set_status(FAULT if end == "fault" else IDLE, summary.reason if end == "fault" and summary else None)
        self.say(f"armctl serve {self.name}: run {info.number} {end} (exit {code})")
        with self._lock:
            self._busy = None

    def close(self) -> None:
        """Undeclare everything, in reverse: the liveliness token first, so clients see the arm go."""
        for declared in reversed(self._declared):
            try:
                declared.undeclare()
            except Exception:  # noqa: BLE001 — a session already closed
                pass

    # -- Zenoh's threads -------------------------------------------------------------------

    def _guarded(self, callback):
        def guarded(arrived) -> None:
            try:
                callback(arrived)
            except Exception:  # noqa: BLE001 — a callback must not die silently in Zenoh's thread
                logger.exception("armctl serve %s: %s failed", self.name, callback.__name__)
        return guarded

    def _on_run(self, query) -> None:
        options = {k: v for k, v in query.parameters}
        client = options.pop("client", None) or None
        detach = options.pop("detach", "false").lower() in ("1", "true", "yes")
        with self._lock:
            busy = self._busy
            if busy is None:
                self._busy = info = RunInfo(next(self._numbers), client, detach or client is None)
        if busy is not None:
            line = (f"armctl: {self.name} is busy: run {busy.number} is in progress; one motion at a time: "
                    f"wait for its end (armctl/{self.name}/events) or stop it; nothing was moved")
            self._reply(query, {"accepted": False, "exit_code": 2, "output": [["stderr", line]]})
            return
        data = query.payload.to_bytes() if query.payload is not None else b""
        threading.Thread(target=self._prepare, args=(query, info, data, options), daemon=True,
                         name=f"armctl-serve-plan-{info.number}").start()

    def _prepare(self, query, info: RunInfo, data: bytes, options: dict[str, str]) -> None:
        self._stop.clear()  # a stop from now on (a stop put, the client gone) stops this run
        try:
            prepared = self.runner.prepare(data, options)
            if prepared.accepted and not info.detach and not self._client_alive(info.client):
                prepared = Prepared(False, 2, [("stderr", f"armctl: the client {info.client} of the run went away "
                                                          "before it began; nothing was moved")])
        except Exception as e:  # noqa: BLE001 — a bug: refused, said, the server goes on
            logger.exception("planning run %d failed", info.number)
            prepared = Prepared(False, 70, [("stderr", f"armctl: internal error: {type(e).__name__}: {e}")])
        if not prepared.accepted:
            with self._lock:
                self._busy = None
            self._reply(query, {"accepted": False, "run": info.number, "exit_code": prepared.exit_code,
                                "output": [list(pair) for pair in prepared.lines]})
            self._event("refused", info, exit_code=prepared.exit_code)
            return
        self._reply(query, {"accepted": True, "run": info.number, "name": self.name, "arm": self.spec.name,
                            "output": [list(pair) for pair in prepared.lines]})
        self._event("accepted", info, client=info.client, detach=info.detach)
        self._ready.put((info, prepared.job))

    def _client_alive(self, client: str) -> bool:
        token = names.client_token(self.name, client)
        if token in self._clients:
            return True
        replies = self.session.liveliness().get(token, timeout=CLIENT_CHECK_TIMEOUT)
        return any(reply.ok is not None for reply in replies)

    def _reply(self, query, answer: dict) -> None:
        try:
            query.reply(names.key(self.name, names.RUN), json.dumps(answer))
        finally:
            query.drop()

    def _on_state(self, query) -> None:
        try:
            query.reply(names.key(self.name, names.STATE), json.dumps(self.state()))
        finally:
            query.drop()

    def _on_stop(self, sample) -> None:
        who = sample.payload.to_string().strip() if sample.payload is not None else ""
        self.request_stop(f"{STOP_REQUESTED} by {who}" if who else STOP_REQUESTED)

    def _on_client(self, sample) -> None:
        import zenoh

        token = str(sample.key_expr)
        if sample.kind == zenoh.SampleKind.PUT:
            self._clients.add(token)
            return
        self._clients.discard(token)
        busy = self._busy
        if busy is not None and not busy.detach and token == names.client_token(self.name, busy.client):
            self.request_stop(f"the client of run {busy.number} disappeared")

    # -- shared ----------------------------------------------------------------------------

    def request_stop(self, reason: str) -> None:
        """Stop the run in progress safely at its next cycle (nothing when none moves)."""
        self._stop_reason = reason
        self._stop.set()

    def stop_wanted(self) -> str | None:
        """The reason a stop was asked for the run in progress, or None."""
        return self._stop_reason if self._stop.is_set() else None

    def _set_status(self, status: str, fault: str | None, from_bus: bool = False) -> None:
        """The arm's status and why it is a fault; `from_bus`: a fault of the bus between runs, which
        clears itself once the arm reads again (a run's fault stays until the next run)."""
        with self._lock:
            self._status, self._fault, self._fault_from_bus = status, fault, from_bus

    def state(self) -> dict:
        """The `state` reply: name, arm, joints, present readings (SI: rad, rad/s, A, °C, V), status."""
        with self._lock:
            reading, polled, read_at, status, fault, busy = self._reading, self._status_polled, self._read_at, \
                self._status, self._fault, self._busy
        readings = readings_of(self.spec, reading, polled)
        return {"name": self.name, "arm": self.spec.name, "joints": list(self.spec.joint_names), "state": status,
                "fault": fault, "run": busy.number if busy is not None and status == RUNNING else None,
                "backend": str(getattr(self.backend, "label", type(self.backend).__name__)), "rate": self.rate,
                "units": self.spec.units.name, "t": read_at,
                "position": [r.position for r in readings.values()],
                "readings": {joint: r._asdict() for joint, r in readings.items()}}

    def _event(self, kind: str, info: RunInfo, **fields) -> None:
        self._events.put(json.dumps({"event": kind, "name": self.name, "run": info.number, **fields},
                                    default=_plain))


def _plain(value):
    """JSON of what a summary or a reading holds beyond plain types (numpy numbers, tuples)."""
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    raise TypeError(f"not JSON: {type(value).__name__}")


class ServedRun:
    """The run sink of a served run (`control.runlog.RunSink`): every cycle's joint state
    published and kept for `state`; the stop asked for raised at the next cycle, as Ctrl-C is."""

    path = None

    def __init__(self, server: ArmServer):
        self.server = server
        self.cycles = 0
        self.summary: RunSummary | None = None
        self._start = 0.0

    def open(self, start: RunStart) -> None:
        self._start = start.wall_start

    def write(self, cycle: Cycle) -> None:
        self.server._observed(cycle.reading)
        self.cycles += 1
        reason = self.server.stop_wanted()
        if reason is not None:
            raise Interrupted(reason)

    def close(self, summary: RunSummary) -> None:
        self.summary = summary


class EventProgress:
    """The progress display of a served run (`control.progress.Progress`): events on `events`,
    an update at most every PROGRESS_PERIOD of wall time and at the last cycle."""

    def __init__(self, server: ArmServer, info: RunInfo):
        self.server, self.info = server, info
        self._cycles, self._next = 0, 0.0

    def start(self, cycles: int, duration: float) -> None:
        self._cycles = cycles
        self.server._event("progress", self.info, phase="start", cycles=cycles, duration=duration)

    def update(self, cycle: int, t: float) -> None:
        now = time.monotonic()
        if now < self._next and cycle < self._cycles:
            return
        self._next = now + PROGRESS_PERIOD
        self.server._event("progress", self.info, phase="update", cycle=cycle, t=t)

    def finish(self, stopped: str) -> None:
        self.server._event("progress", self.info, phase="finish", stopped=stopped)
