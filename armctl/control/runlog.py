"""The record of one controller run: the sinks the loop feeds every cycle, the CSV log, the summary.

A sink (`RunSink`) is opened with a `RunStart` before the first command, given every `Cycle`
as it ends and closed with the run's `RunSummary` on every way out, so a log is complete up to
a fault or Ctrl-C. The loop takes a list of them; the CSV log (`RunLog`) is one, the views
(MCAP, Rerun, video in `armctl.views`) are others.

CSV columns, the unit in brackets in each name (a plain header line that pandas, numpy,
PlotJuggler and spreadsheets read as it is; a comment line above it would be taken for the
header by numpy's ``names=True`` and by PlotJuggler): ``t [s]`` (trajectory time at which the
cycle's command was sent), then ``<joint>_cmd [rad]`` and ``<joint>_meas [rad]`` for every
joint in chain order; ``_meas`` is the position read back at the end of that cycle (one period
later). Rows are flushed as they are written.
"""

from __future__ import annotations

import csv
import dataclasses
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import NamedTuple, Protocol

import numpy as np

from armctl.errors import InputError, ShapeError

CMD_SUFFIX = "_cmd"
MEAS_SUFFIX = "_meas"
TIME_COLUMN = "t [s]"
ANGLE_UNIT = " [rad]"


class RunStart(NamedTuple):
    """What a sink is told when a run begins, before the first command."""

    joint_names: tuple[str, ...]
    rate: float  # [Hz]
    wall_start: float  # [s] UNIX time when the run's clock was 0 (just before the first command)
    times: np.ndarray  # (N,) [s] trajectory times of the planned cycles
    targets: np.ndarray  # (N, n) [rad] the planned joint angles at those times (before clamping)
    trajectory: object  # what is executed (a planning Plan also has `keyframes`)
    backend: object  # the backend: a sink may read its `label`, and `current`, `status` where it has them


class Cycle(NamedTuple):
    """One cycle as it ended."""

    index: int  # 0, 1, ...
    t: float  # [s] trajectory time the command was sent at
    sent: float  # [s] run clock when the command went out (the previous cycle's read; 0 first)
    clock: float  # [s] run clock (the backend's, from the run's start) at the read
    command: np.ndarray  # (n,) [rad] as sent, after the clamps
    reading: object  # the backend's JointState: position [rad], velocity [rad/s], effort [N m]


class RunSink(Protocol):
    """A recipient of every cycle of a run (see the module doc); `cycles` counts those written,
    `path` is the file it writes (None for a viewer it streams to)."""

    path: Path | None
    cycles: int

    def open(self, start: RunStart) -> None:
        """Before the first command; OSError when its file cannot be written."""

    def write(self, cycle: Cycle) -> None:
        """One cycle, right after its read: cheap (the loop waits for it)."""

    def close(self, summary: RunSummary) -> None:
        """After the safe stop, with what the run did (partial after a fault)."""


def log_columns(joint_names: Sequence[str]) -> list[str]:
    """The header of a CSV run log: ``t [s]``, then ``<joint>_cmd [rad]``, ``<joint>_meas [rad]`` per joint."""
    columns = [TIME_COLUMN]
    for name in joint_names:
        columns += [name + CMD_SUFFIX + ANGLE_UNIT, name + MEAS_SUFFIX + ANGLE_UNIT]
    return columns


class RunLog:
    """The CSV run log (see the module doc), written to `path`: a `RunSink`."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.cycles = 0
        self._file = None

    def open(self, start: RunStart) -> None:
        self.joint_names = tuple(start.joint_names)
        self._file = self.path.open("w", newline="", encoding="utf-8")
        self._file.write(",".join(log_columns(self.joint_names)) + "\n")
        self._file.flush()
        self._row = "{:.6f}" + ",{!r}" * (2 * len(self.joint_names)) + "\n"
        self._pairs = np.empty(2 * len(self.joint_names))

    def write(self, cycle: Cycle) -> None:
        """One row: time `t` [s], commanded and measured positions [rad]; flushed."""
        pairs = self._pairs
        pairs[0::2] = cycle.command
        pairs[1::2] = cycle.reading.position
        self._file.write(self._row.format(cycle.t, *pairs.tolist()))
        self._file.flush()
        self.cycles += 1

    def close(self, summary: RunSummary | None = None) -> None:
        if self._file is not None:
            self._file.close()


class LoggedRun(NamedTuple):
    """A run log read back."""

    joint_names: tuple[str, ...]
    t: np.ndarray  # (N,) [s]
    command: np.ndarray  # (N, n) [rad]
    measured: np.ndarray  # (N, n) [rad]


def read_run_log(path: str | Path) -> LoggedRun:
    """Read a CSV run log written by `RunLog` (ShapeError if its columns are not a run log's)."""
    with Path(path).open(newline="", encoding="utf-8") as f:
        reader = csv.reader(f)
        header = next(reader, [])
        rows = [[float(x) for x in row] for row in reader]
    names = tuple(c.removesuffix(ANGLE_UNIT).removesuffix(CMD_SUFFIX) for c in header[1::2])
    if not header or log_columns(names) != header:
        raise ShapeError(f"{path}: expected the columns {TIME_COLUMN}, <joint>{CMD_SUFFIX}{ANGLE_UNIT}, "
                         f"<joint>{MEAS_SUFFIX}{ANGLE_UNIT}, ...; got {header}")
    data = np.array(rows, dtype=float).reshape(len(rows), len(header))
    return LoggedRun(names, data[:, 0], data[:, 1::2], data[:, 2::2])


class TrackingStats:
    """Running RMS and maximum of the per-joint tracking error |cmd - meas| [rad]."""

    def __init__(self, n: int):
        self.count = 0
        self._sum_squares = np.zeros(n)
        self.max = np.zeros(n)

    def add(self, error: np.ndarray) -> None:
        """One cycle's absolute errors (n,) [rad]."""
        self.count += 1
        self._sum_squares += error * error
        np.maximum(self.max, error, out=self.max)

    @property
    def rms(self) -> np.ndarray:
        """(n,) [rad]; zeros before the first cycle."""
        return np.sqrt(self._sum_squares / max(self.count, 1))


def stats_dict(stats) -> dict[str, object]:
    """A backend's `.stats` (with `as_dict()`, NamedTuple, dataclass, mapping or object) as a dict."""
    if stats is None:
        return {}
    if callable(getattr(stats, "as_dict", None)):
        return dict(stats.as_dict())
    if isinstance(stats, Mapping):
        return dict(stats)
    if hasattr(stats, "_asdict"):
        return dict(stats._asdict())
    if dataclasses.is_dataclass(stats):
        return dataclasses.asdict(stats)
    return {k: v for k, v in vars(stats).items() if not k.startswith("_")}


STOP_REASONS = ("completed", "fault", "interrupted", "error")


OVERRUN_SHARE = 0.1  # more overrunning cycles than this share (over a second, or a run) is worth a warning


def overrun_warning(overruns: int, cycles: int) -> str:
    """What to say when `overruns` of `cycles` missed their deadline."""
    return (f"{overruns} of {cycles} cycles overran their deadline: the bus or the machine is too slow for "
            "this rate (check the USB adapter's latency timer, e.g. 1 ms, the baud rate, the servos' Return "
            "Delay Time, or lower --rate)")


def _in_words(stats: Mapping[str, object]) -> str:
    """Backend counters as a phrase: "1200 transactions, 3 retries, 1 failure (There is no status packet!)"."""
    parts = []
    for key, value in stats.items():
        if isinstance(value, Mapping):
            count = sum(int(v) for v in value.values())
            if count:
                detail = "; ".join(f"{k.removeprefix('[TxRxResult] ')} × {v}" for k, v in value.items())
                parts.append(f"{count} {_plural(key, count)} ({detail})")
            else:
                parts.append(f"no {key}")
        else:
            parts.append(f"{value} {_plural(key, value)}")
    return ", ".join(parts)


def _plural(word: str, count) -> str:
    """`word` (a counter's name, plural: "retries") in the singular for a count of 1."""
    word = word.replace("_", " ")
    if count != 1:
        return word
    return word[:-3] + "y" if word.endswith("ies") else word[:-1] if word.endswith("s") else word


def _plain(value):
    """Backend counters (mappings of numbers, numpy scalars included) as plain Python values."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, np.generic):
        return value.item()
    return value if isinstance(value, (bool, int, float, str)) or value is None else str(value)


@dataclasses.dataclass(frozen=True)
class RunSummary:
    """What one run did. Per-joint arrays are (n,) in chain order; errors in [rad]."""

    joint_names: tuple[str, ...]
    rate: float  # [Hz]
    cycles: int  # cycles executed (one command and one read each)
    planned_cycles: int
    duration: float  # [s] backend clock from the first command to the last read
    rms_error: np.ndarray  # (n,) [rad] RMS of |cmd - meas|
    max_error: np.ndarray  # (n,) [rad]
    position_clamps: np.ndarray  # (n,) int: cycles whose command was clamped to the joint limits
    velocity_clamps: np.ndarray  # (n,) int: cycles clamped to max_velocity / rate
    overruns: int  # cycles whose work ended after their deadline
    stopped: str  # one of STOP_REASONS
    reason: str = ""  # why it stopped early ("" when completed)
    backend_stats: Mapping[str, object] = dataclasses.field(default_factory=dict)
    loop_time: float = 0.0  # [s] wall time of the loop spent outside backend calls
    prepare_time: float = 0.0  # [s] wall time of sampling and IK for all cycles before the loop
    torque: str = ""  # at the end: "off" (acknowledged), "held", "not confirmed off: <why>"; "" unknown

    def __post_init__(self):
        n = len(self.joint_names)
        for name in ("rms_error", "max_error", "position_clamps", "velocity_clamps"):
            value = np.array(getattr(self, name))
            if value.shape != (n,):
                raise ShapeError(f"RunSummary.{name}: expected shape ({n},), got {value.shape}")
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        if self.stopped not in STOP_REASONS:
            raise InputError(f"RunSummary.stopped: expected one of {', '.join(STOP_REASONS)}, "
                             f"got {self.stopped!r}")

    def as_dict(self) -> dict[str, object]:
        """The summary as plain numbers and strings (per joint: a mapping joint -> value), e.g. for YAML."""
        per_joint = {"rms_error_deg": np.degrees(self.rms_error), "max_error_deg": np.degrees(self.max_error),
                     "position_clamps": self.position_clamps, "velocity_clamps": self.velocity_clamps}
        fields = {"stopped": self.stopped, "reason": self.reason, "cycles": self.cycles,
                  "planned_cycles": self.planned_cycles, "rate_hz": float(self.rate), "duration_s": float(self.duration),
                  "overruns": self.overruns, "torque": self.torque}
        fields.update({key: {name: value.item() for name, value in zip(self.joint_names, values)}
                       for key, values in per_joint.items()})
        fields["backend"] = _plain(self.backend_stats)
        return fields

    @property
    def clamps(self) -> dict[str, int]:
        """Joint -> cycles with any clamp (position or velocity)."""
        total = self.position_clamps + self.velocity_clamps
        return {name: int(c) for name, c in zip(self.joint_names, total)}

    @property
    def overrun_warning(self) -> str:
        """A warning when more than OVERRUN_SHARE of the cycles overran ("" otherwise), with the likely cause."""
        if not self.cycles or self.overruns <= OVERRUN_SHARE * self.cycles:
            return ""
        return overrun_warning(self.overruns, self.cycles)

    @property
    def overhead_per_cycle(self) -> float:
        """[s] mean loop time outside the backend per cycle (NaN before the first cycle)."""
        return self.loop_time / self.cycles if self.cycles else math.nan

    def render(self) -> str:
        """A few lines for people (angles in degrees)."""
        head = (f"{self.stopped}: {self.cycles} of {self.planned_cycles} cycles at {self.rate:g} Hz, "
                f"{self.duration:.3f} s, {self.overruns} overrun{'s' if self.overruns != 1 else ''}")
        lines = [head + (f" ({self.reason})" if self.reason else "")]
        width = max(len("joint"), *(len(n) for n in self.joint_names))
        lines.append(f"{'joint':<{width}}  rms err [deg]  max err [deg]  clamps pos/vel")
        for i, name in enumerate(self.joint_names):
            lines.append(f"{name:<{width}}  {math.degrees(self.rms_error[i]):13.3f}  "
                         f"{math.degrees(self.max_error[i]):13.3f}  "
                         f"{self.position_clamps[i]:>7d}/{self.velocity_clamps[i]:d}")
        if self.backend_stats:
            lines.append("backend: " + _in_words(self.backend_stats))
        if self.torque:
            lines.append(f"torque: {self.torque}")
        if self.overrun_warning:
            lines.append(f"warning: {self.overrun_warning}")
        if self.cycles:
            lines.append(f"loop overhead: {self.overhead_per_cycle * 1e6:.1f} us/cycle "
                         f"(+ {self.prepare_time * 1e3:.1f} ms to prepare)")
        return "\n".join(lines)
