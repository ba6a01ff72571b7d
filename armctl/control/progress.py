"""How a run shows its progress: a rich progress bar on a terminal, plain lines otherwise.

The controller never prints: it calls a progress object that the CLI hands in. Any object
with these three methods will do (`Progress`):

- ``start(cycles, duration)``: before the first cycle; `cycles` planned, `duration` [s];
- ``update(cycle, t)``: after each cycle; `cycle` done so far (1-based), `t` [s] trajectory time;
- ``finish(stopped)``: after the last cycle, on every exit path; `stopped` is a
  `armctl.control.runlog.STOP_REASONS` entry.

Both implementations here throttle themselves on the wall clock, so `update` costs next to
nothing on the cycles where nothing is shown.
"""

from __future__ import annotations

import math
import time
from typing import Protocol, TextIO, runtime_checkable

from rich.console import Console
from rich.progress import BarColumn, Progress as RichBar, TextColumn, TimeRemainingColumn

from armctl.errors import InputError

MIN_DURATION = 3.0  # [s] shorter runs show no progress
PLAIN_FRACTION = 0.1  # plain lines every 10 % ...
PLAIN_INTERVAL = 5.0  # [s] ... or every 5 s of wall time, whichever comes first
BAR_INTERVAL = 0.1  # [s] wall time between progress-bar refreshes


@runtime_checkable
class Progress(Protocol):
    def start(self, cycles: int, duration: float) -> None: ...

    def update(self, cycle: int, t: float) -> None: ...

    def finish(self, stopped: str) -> None: ...


class PlainProgress:
    """Lines like ``run: 40% (4.00 of 10.00 s, 400/1000 cycles)`` on `stream`."""

    def __init__(self, stream: TextIO, *, fraction: float = PLAIN_FRACTION, interval: float = PLAIN_INTERVAL,
                 clock=time.monotonic):
        if not (0 < fraction <= 1 and interval > 0):
            raise InputError(f"PlainProgress: expected 0 < fraction <= 1 and interval > 0, got {fraction!r}, {interval!r}")
        self.stream = stream
        self.fraction = fraction
        self.interval = interval
        self._clock = clock
        self._cycles = 0
        self._duration = 0.0
        self._mark = 1
        self._next_cycle = 0
        self._next_time = 0.0

    def start(self, cycles: int, duration: float) -> None:
        self._cycles, self._duration = cycles, duration
        self._mark = 1
        self._next_cycle = self._mark_cycle()
        self._next_time = self._clock() + self.interval
        self._line(f"run: {cycles} cycles, {duration:.2f} s")

    def _mark_cycle(self) -> int:
        """The cycle at which the fraction `_mark` * `fraction` of the run is done."""
        return min(self._cycles, math.ceil(self._mark * self.fraction * self._cycles - 1e-9))

    def update(self, cycle: int, t: float) -> None:
        if cycle < self._next_cycle and (cycle & 63 or self._clock() < self._next_time):
            return  # the clock is looked at every 64th cycle only
        while self._next_cycle <= cycle and self._next_cycle < self._cycles:
            self._mark += 1
            self._next_cycle = self._mark_cycle()
        if cycle >= self._cycles:
            self._next_cycle = self._cycles + 1
        self._next_time = self._clock() + self.interval
        percent = 100 * cycle / self._cycles if self._cycles else 100
        self._line(f"run: {percent:3.0f}% ({t:.2f} of {self._duration:.2f} s, {cycle}/{self._cycles} cycles)")

    def finish(self, stopped: str) -> None:
        self._line(f"run: {stopped}")

    def _line(self, text: str) -> None:
        self.stream.write(text + "\n")
        self.stream.flush()


class BarProgress:
    """A rich progress bar on the terminal `stream`, redrawn at most every `BAR_INTERVAL` s."""

    def __init__(self, stream: TextIO, *, clock=time.monotonic):
        self._console = Console(file=stream)
        self._clock = clock
        self._bar: RichBar | None = None
        self._task = None
        self._next_time = 0.0
        self._t = 0.0

    def start(self, cycles: int, duration: float) -> None:
        self._bar = RichBar(TextColumn("run"), BarColumn(), TextColumn("{task.fields[t]:.2f}/{task.total:.2f} s"),
                            TimeRemainingColumn(), console=self._console, auto_refresh=False, transient=False)
        self._task = self._bar.add_task("run", total=duration, t=0.0)
        self._bar.start()

    def update(self, cycle: int, t: float) -> None:
        self._t = t
        now = self._clock()
        if now < self._next_time or self._bar is None:
            return
        self._next_time = now + BAR_INTERVAL
        self._bar.update(self._task, completed=t, t=t, refresh=True)

    def finish(self, stopped: str) -> None:
        if self._bar is None:
            return
        self._bar.update(self._task, completed=self._t, t=self._t, refresh=True)
        self._bar.stop()
        self._bar = None
        self._console.print(f"run: {stopped}")


def progress_for(stream: TextIO, duration: float, *, min_duration: float = MIN_DURATION) -> Progress | None:
    """The progress display for a run of `duration` [s] on `stream`: a bar on a terminal, plain
    lines otherwise, None for runs shorter than `min_duration` [s]."""
    if duration < min_duration:
        return None
    isatty = getattr(stream, "isatty", None)
    return BarProgress(stream) if isatty is not None and isatty() else PlainProgress(stream)
