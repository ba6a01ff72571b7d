"""One safe stop for every way out: Ctrl-C, SIGTERM (kill, systemd) and SIGHUP (a closed terminal).

`stop_on_signals(escape)` is for a program's main thread around a run (the `armctl` command
line uses it; the Python API leaves the process's signal handlers alone). The first of these
signals raises `Interrupted` (a KeyboardInterrupt naming the signal), which the control loop
turns into its safe stop: hold, torque policy, complete log and summary. A second signal
while that stop runs is only counted ("stopping safely..."), so it cannot cut the stop
short; a third calls `escape()` (a best-effort torque off) and ends the process at once with
exit code 1, so a hung stop can always be left.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
SIGNAL_NAMES = {signal.SIGINT: "Ctrl-C", signal.SIGTERM: "SIGTERM", signal.SIGHUP: "SIGHUP (terminal closed)"}
ESCAPE_AFTER = 3  # the signal that ends the process at once


class Interrupted(KeyboardInterrupt):
    """A stop signal arrived; `reason` names it ("Ctrl-C", "SIGTERM", ...)."""

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


@contextlib.contextmanager
def stop_on_signals(escape: Callable[[], None]) -> Iterator[None]:
    """Within the block, SIGINT, SIGTERM and SIGHUP stop the run once (see the module's docstring);
    the previous handlers come back after it. Only in the main thread (elsewhere: no change)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    received = 0

    def handle(number, frame) -> None:
        nonlocal received
        received += 1
        name = SIGNAL_NAMES.get(number, signal.Signals(number).name)
        if number == signal.SIGHUP:
            _leave_closed_terminal()
        if received == 1:
            raise Interrupted(name)
        if received < ESCAPE_AFTER:
            _say(f"{name}: stopping safely; send it once more to abort at once (best-effort torque off)")
            return
        _say(f"{name}: aborting now; torque off (best effort, not confirmed)")
        try:
            escape()
        finally:
            os._exit(1)

    previous = {number: signal.signal(number, handle) for number in STOP_SIGNALS}
    try:
        yield
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)


def _leave_closed_terminal() -> None:
    """Point standard output and error that are a terminal (now closed) at /dev/null, so that the
    stop's lines cannot fail with EIO and end the stop early (the run log keeps the record)."""
    with contextlib.suppress(OSError):
        null = os.open(os.devnull, os.O_WRONLY)
        for fd in (1, 2):
            if os.isatty(fd):
                os.dup2(null, fd)
        os.close(null)


def _say(line: str) -> None:
    with contextlib.suppress(OSError, ValueError):  # stderr closed or gone with the terminal
        print(f"armctl: {line}", file=sys.stderr, flush=True)
