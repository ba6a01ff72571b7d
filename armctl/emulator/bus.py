"""`VirtualBus`: a virtual Dynamixel bus served from a process of its own.

A `BusServer` (`armctl.emulator.server`) answers on its pseudo-terminal from a thread, and a
Python thread needs the interpreter lock for every reply. A client in the same process
holds that lock while it works (dynamixel-sdk polls its port in a busy loop), so an
in-process server answers late, at random. `VirtualBus` forks a child process that runs the
server and nothing else: its replies wait for no client. This process keeps the server's
Python API through proxies: `servo(id)` and `backend` forward attribute reads and method
calls to the child (values come back as copies), and the bus's own methods are forwarded
alike. No interpreter-wide setting of this process is changed.

    with VirtualBus(arm, faults=Faults(drop=0.01)) as bus:
        port = PortHandler(bus.port)
        bus.servo(2).get("Present_Position")

The server is built here, so a bad arm, backend or fault raises at once, in this process;
the child starts it. The child stops when `stop()` is called, and by itself when this
process goes away (its end of the pipe closes).
"""

from __future__ import annotations

import functools
import gc
import os
import pickle
import resource
import threading
import time
from collections.abc import Mapping
from multiprocessing import Pipe

from armctl.config.arm import ArmSpec
from armctl.emulator.faults import Faults
from armctl.emulator.server import BusServer
from armctl.errors import HardwareError

START_TIMEOUT = 30.0  # [s] for the child to open its pty and connect its backend (MuJoCo compiles a model)
STOP_TIMEOUT = 5.0  # [s] for the child to stop serving and close its backend
_CALLABLE = "callable"


class _Remote:
    """An object of the child (a servo, the backend): attribute reads and method calls go there."""

    def __init__(self, bus: VirtualBus, target: tuple):
        object.__setattr__(self, "_bus", bus)
        object.__setattr__(self, "_target", target)

    def __getattr__(self, name: str):
        if name.startswith("__"):
            raise AttributeError(name)
        value = self._bus._ask("get", self._target, name)
        if value == _CALLABLE:
            return functools.partial(self._bus._ask, "call", self._target, name)
        return value

    def __setattr__(self, name: str, value) -> None:
        raise AttributeError(f"{name}: a virtual bus object is changed through its methods (it lives in the "
                             "bus's process)")

    def __repr__(self) -> str:
        return f"<{' '.join(map(str, self._target))} of the virtual bus on {self._bus.port}>"


class VirtualBus:
    """Protocol 2.0 servos of `arm` on a pseudo-terminal, served by a child process.

    The arguments are `BusServer`'s: backend (any `Backend` over the arm's joints, default
    ideal-profile servos; it is connected and driven in the child), faults, overload_time,
    firmware.
    """

    def __init__(self, arm: ArmSpec, *, backend=None, faults: Faults = Faults(), overload_time: float = 1.0,
                 firmware: int | Mapping[int, int] | None = None):
        self._server = BusServer(arm, backend=backend, faults=faults, overload_time=overload_time,
                                 firmware=firmware)
        self.arm = arm
        self.faults = faults
        self.port = ""
        self._pid = 0
        self._pipe = None
        self._lock = threading.Lock()  # one request on the pipe at a time
        self._epoch = 0.0  # [s] monotonic time of bus time 0 (CLOCK_MONOTONIC is system-wide)

    # --- lifecycle --------------------------------------------------------------------
    def start(self) -> VirtualBus:
        """Fork the serving process and wait until it serves; `self.port` is its device path."""
        if self._pid:
            raise HardwareError(f"the virtual bus on {self.port} is already serving")
        ours, theirs = Pipe()
        pid = os.fork()
        if pid == 0:  # the child: serve, then leave without running this process's exit handlers
            status = 1
            try:
                gc.freeze()  # what it inherited is never collected here: no finalizer closes a reused fd
                ours.close()
                _keep_only((theirs.fileno(),))
                status = _serve(self._server, theirs)
            finally:
                os._exit(status)
        theirs.close()
        self._pid, self._pipe = pid, ours
        if not ours.poll(START_TIMEOUT):
            self._reap(kill=True)
            raise HardwareError(f"the virtual bus did not start within {START_TIMEOUT:g} s")
        kind, value = ours.recv()
        if kind == "error":
            self._reap(kill=False)
            raise value
        self.port, self._epoch = value
        return self

    def stop(self) -> None:
        """Stop serving: the child closes its backend and its pty and exits (idempotent)."""
        if not self._pid:
            return
        try:
            with self._lock:
                self._pipe.send(("stop",))
                self._pipe.poll(STOP_TIMEOUT)
        except (BrokenPipeError, EOFError, OSError):
            pass  # the child is gone already
        self._reap(kill=False)

    def _reap(self, kill: bool) -> None:
        deadline = time.monotonic() + (0.0 if kill else STOP_TIMEOUT)
        while True:
            done, _ = os.waitpid(self._pid, os.WNOHANG)
            if done or time.monotonic() >= deadline:
                break
            time.sleep(0.01)
        if not done:
            os.kill(self._pid, 9)
            os.waitpid(self._pid, 0)
        self._pipe.close()
        self._pid, self._pipe = 0, None

    def __enter__(self) -> VirtualBus:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    # --- the server's API, here -------------------------------------------------------
    def _ask(self, op: str, target: tuple, name: str, *args, **kwargs):
        if not self._pid:
            raise HardwareError("the virtual bus is not serving: start() it first")
        with self._lock:
            self._pipe.send((op, target, name, args, kwargs))
            kind, value = self._pipe.recv()
        if kind == "error":
            raise value
        return value

    def now(self) -> float:
        """The bus clock [s]: wall time since start, aligned with the backend clock."""
        return time.monotonic() - self._epoch

    @property
    def serving(self) -> bool:
        """True while the child serves."""
        return bool(self._pid) and self._ask("get", ("bus",), "serving")

    @property
    def failure(self) -> Exception | None:
        """What stopped the serving thread, if anything did."""
        return self._ask("get", ("bus",), "failure")

    def servo(self, servo_id: int) -> _Remote:
        """Servo `servo_id` (its control table and rules: `armctl.emulator.servo.VirtualServo`)."""
        self._ask("get", ("servo", servo_id), "id")  # KeyError for an unknown id, here
        return _Remote(self, ("servo", servo_id))

    @property
    def servos(self) -> list[_Remote]:
        return [_Remote(self, ("servo", joint.servo.id)) for joint in self.arm.joints]

    @property
    def backend(self) -> _Remote:
        """The backend whose joints the servos are, as the child drives it."""
        return _Remote(self, ("backend",))

    def __getattr__(self, name: str):  # stats, reset_stats, remove_servo, raise_error, ...
        if name.startswith("_") or not hasattr(BusServer, name):
            raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")
        return getattr(_Remote(self, ("bus",)), name)


def _keep_only(descriptors: tuple[int, ...]) -> None:
    """Close every inherited descriptor above stderr but `descriptors`: a serial port or pty
    this process had open must not stay open (or locked) because the child still holds it."""
    limit = resource.getrlimit(resource.RLIMIT_NOFILE)[0]
    low = 3
    for fd in sorted(descriptors):
        os.closerange(low, fd)
        low = fd + 1
    os.closerange(low, limit)


def _serve(server: BusServer, pipe) -> int:
    """The child: start the server, then answer the parent's requests until told to stop or
    the parent goes away; the exit status."""
    try:
        server.start()
    except BaseException as e:  # noqa: BLE001 - every failure is the parent's to report
        pipe.send(("error", _sendable(e)))
        return 1
    pipe.send(("ok", (server.port, time.monotonic() - server.now())))
    try:
        while True:
            try:
                request = pipe.recv()
            except (EOFError, OSError):
                return 0  # the parent is gone
            if request[0] == "stop":
                return 0
            reply = _answer(server, *request)
            try:
                pipe.send(reply)
            except (pickle.PicklingError, TypeError, AttributeError) as e:  # a value that cannot cross
                pipe.send(("error", HardwareError(f"{request[2]}: its value cannot be sent from the bus's "
                                                  f"process: {e}")))
    finally:
        server.stop()
        try:
            pipe.send(("ok", None))
        except OSError:
            pass


def _answer(server: BusServer, op: str, target: tuple, name: str, args: tuple, kwargs: dict) -> tuple:
    try:
        if target[0] == "bus":
            owner = server
        elif target[0] == "servo":
            owner = server.servo(target[1])
        else:
            owner = server.backend
        value = getattr(owner, name)
        if op == "get":
            return ("ok", _CALLABLE if callable(value) else value)
        return ("ok", value(*args, **kwargs))
    except Exception as e:  # noqa: BLE001 - raised again in the parent
        return ("error", _sendable(e))


def _sendable(error: BaseException) -> BaseException:
    """`error`, or a HardwareError with its text where it cannot be pickled across the pipe."""
    try:
        pickle.loads(pickle.dumps(error))
        return error
    except Exception:  # noqa: BLE001
        return HardwareError(f"{type(error).__name__}: {error}")
