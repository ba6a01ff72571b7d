"""The fixed-rate control loop: trajectory -> IK -> safety clamps -> backend, read back, recorded.

`run` owns the backend for the run: it connects it (as a context manager), reads the present
position, solves IK for every cycle in one batch (continuity from the present position and
from cycle to cycle), then, at `rate` Hz on the backend's clock (simulation time with MuJoCo,
the monotonic wall clock with servos): clamp to the joint limits and to max_velocity / rate
from the previous command, `command`, `wait_until` the next tick, `read`, check the tracking
error, log. On a fault, a backend error or Ctrl-C motion stops (the measured position is
commanded); on every exit the torque policy applies and the backend is closed.

All cycles are solved before the loop (about 10 us a cycle, n floats a cycle kept), so the
loop itself only indexes, clamps and records: tens of microseconds a cycle, 1 kHz fits.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import math
import numbers
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from armctl.errors import HardwareError, InputError, PlanningError
from armctl.control.runlog import (OVERRUN_SHARE, Cycle, RunLog, RunSink, RunStart, RunSummary, TrackingStats,
                                   overrun_warning, stats_dict)

logger = logging.getLogger(__name__)

DEFAULT_RATE = 100.0  # [Hz]
SOLVE_CHUNK = 8192  # cycles solved in one IK batch (a few MB of intermediates)
_START_TOLERANCE = 1e-9  # [rad] slack on the first-step check
_TIME_TOLERANCE = 1e-9  # [s] k·dt rounding in how long a tracking error lasted


@dataclass(frozen=True)
class SafetyLimits:
    """When a run is a fault, and what happens to torque when it ends.

    tracking_error [rad] held for longer than tracking_time [s] on any joint is a fault;
    torque_off_on_exit: True -> `backend.disable()` on every exit, False -> the joints keep
    holding; None -> the arm file's `torque_off_on_exit`.
    """

    tracking_error: float = math.radians(15.0)  # [rad]
    tracking_time: float = 0.2  # [s]
    torque_off_on_exit: bool | None = None

    def __post_init__(self):
        if not (math.isfinite(self.tracking_error) and self.tracking_error > 0):
            raise InputError(f"SafetyLimits.tracking_error: expected a positive angle [rad], "
                             f"got {self.tracking_error!r}")
        if not (math.isfinite(self.tracking_time) and self.tracking_time >= 0):
            raise InputError(f"SafetyLimits.tracking_time: expected a time >= 0 s, got {self.tracking_time!r}")


def cycle_times(duration: float, rate: float) -> np.ndarray:
    """(N,) trajectory times [s] of the cycles: 0, 1/rate, ... and `duration` itself last."""
    dt = 1.0 / rate
    steps = max(0, math.ceil(duration / dt - 1e-9))
    times = np.arange(steps + 1) * dt
    times[-1] = duration
    return times


def solve_cycles(trajectory, arm, times: np.ndarray, present: np.ndarray, *, chunk: int = SOLVE_CHUNK
                 ) -> np.ndarray:
    """(N, n) joint angles [rad] at the cycle `times` (N,) [s]: batch IK along the path.

    Each batch is a sequence (`Arm.ik` treats the last axis as a path), so cycle k continues
    from cycle k-1 and cycle 0 from `present` (n,) [rad], as if solved cycle by cycle; batches
    of `chunk` cycles bound the memory of long runs. Limits are not checked here: the loop
    clamps to them and counts every clamp. A planner `Plan` gives its own `joint_angles` — the
    joint path its limit and speed checks passed, each segment solved from its keyframe.
    """
    if hasattr(trajectory, "joint_angles"):  # an armctl.planning.planner.Plan: the joint path it checked
        return np.asarray(trajectory.joint_angles(times), dtype=float)
    angles = np.empty((len(times), len(present)))
    previous = np.asarray(present, dtype=float)
    for first in range(0, len(times), chunk):
        part = slice(first, first + chunk)
        orientations = trajectory.sample(times[part], clamp=True)
        angles[part] = arm.ik(orientations, previous, check_limits=False).angles
        previous = angles[part][-1]
    return angles


def _check_start(first: np.ndarray, present: np.ndarray, step: np.ndarray, names, rate: float) -> None:
    jump = np.abs(first - present)
    too_far = np.flatnonzero(jump > step + _START_TOLERANCE)
    if too_far.size:
        parts = ", ".join(f"{names[i]} by {math.degrees(jump[i]):.2f} deg (one cycle at {rate:g} Hz allows "
                          f"{math.degrees(step[i]):.2f} deg)" for i in too_far)
        raise PlanningError(f"the trajectory starts away from the arm's present position: the first "
                            f"command would jump {parts}; plan from the present position (plan(..., "
                            "start=present angles) begins with a move there); nothing was moved")


class _TrackingWatch:
    """Turns per-cycle tracking errors into a fault when one stays beyond the bound too long."""

    def __init__(self, limits: SafetyLimits, names: tuple[str, ...]):
        self.bound = limits.tracking_error
        self.hold = limits.tracking_time
        self.names = names
        self.since = np.full(len(names), math.nan)  # [s] when each joint went beyond the bound

    def check(self, error: np.ndarray, t: float) -> None:
        beyond = error > self.bound
        if not beyond.any():
            if not np.isnan(self.since).all():
                self.since[:] = math.nan
            return
        self.since[~beyond] = math.nan
        self.since[beyond & np.isnan(self.since)] = t
        lasted = t - self.since
        worst = np.flatnonzero(lasted >= self.hold - _TIME_TOLERANCE)  # NaN compares False
        if worst.size:
            i = worst[np.argmax(error[worst])]
            raise HardwareError(f"tracking fault on joint {self.names[i]}: |command - measured| = "
                                f"{math.degrees(error[i]):.1f} deg, beyond {math.degrees(self.bound):.1f} deg "
                                f"for {lasted[i]:.3f} s (limit {self.hold:g} s); motion stopped")


def _safe_stop(backend, lower: np.ndarray, upper: np.ndarray, last: np.ndarray, torque_off: bool,
               cause: BaseException | None = None) -> str:
    """Hold where the arm is, then apply the torque policy; what became of the torque: "off"
    (acknowledged), "held", or "not confirmed off: <why>". Never raises: what fails is logged
    in one line (its traceback at debug level; not at all when it is the `cause` of the stop
    again, e.g. a servo's hardware error read once more), and an interruption does not cut the
    stop short."""
    held = last
    try:
        held = backend.read().position
    except (Exception, KeyboardInterrupt) as e:
        if str(e) != str(cause):
            _stop_step_failed("reading the position failed; holding the last measured one", e)
    if held is not None:  # None: stopped before the first reading, the servos hold what they have
        try:
            backend.command(np.clip(held, lower, upper))
        except (Exception, KeyboardInterrupt) as e:
            _stop_step_failed("commanding the hold position failed", e)
    if not torque_off:
        return "held"
    try:
        backend.disable()
    except (Exception, KeyboardInterrupt) as e:
        _stop_step_failed("torque off failed", e)
        return f"not confirmed off: {e}"
    return "off"


def _stop_step_failed(what: str, error: BaseException) -> None:
    logger.error("safe stop: %s: %s", what, error)
    logger.debug("safe stop: %s", what, exc_info=error)


def _stop_reason(error: BaseException) -> tuple[str, str]:
    """(RunSummary.stopped, reason) for an exception that ended a run."""
    if isinstance(error, KeyboardInterrupt):
        return "interrupted", getattr(error, "reason", "Ctrl-C")  # armctl.control.signals.Interrupted names its signal
    if isinstance(error, HardwareError):
        return "fault", str(error)
    return "error", f"{type(error).__name__}: {error}"


class _Cycles:
    """The loop proper over precomputed targets, and what it has counted so far."""

    def __init__(self, arm, backend, rate: float, limits: SafetyLimits, names: tuple[str, ...]):
        self.backend = backend
        self.names = names
        self.rate = float(rate)
        self.dt = 1.0 / rate
        self.lower = np.asarray(arm.lower, dtype=float)
        self.upper = np.asarray(arm.upper, dtype=float)
        self.step = np.asarray(arm.max_velocity, dtype=float) * self.dt  # [rad] per cycle
        self.watch = _TrackingWatch(limits, names)
        n = len(names)
        self.tracking = TrackingStats(n)
        self.position_clamps = np.zeros(n, dtype=int)
        self.velocity_clamps = np.zeros(n, dtype=int)
        self.cycles = self.overruns = 0
        self.window = max(1, round(rate))  # cycles in one second, over which overruns are watched
        self.window_start = 0  # overruns at the start of the current window
        self.overruns_warned = False
        self.planned = 0
        self.t0 = self.t_end = math.nan
        self.loop_time = self.prepare_time = 0.0
        self.measured: np.ndarray | None = None

    def execute(self, times: np.ndarray, targets: np.ndarray, start: np.ndarray, record: _Recording | None,
                progress, realtime: bool) -> None:
        """Cycle k: clamp targets[k], command, wait for the next tick, read, check, log.

        Ticks are `dt` apart on the backend clock. A cycle whose command goes out after its
        tick is an overrun; the schedule then slips so the next tick is a full period after
        that command: the trajectory runs late, but commands never follow each other faster
        than `dt`, so the velocity clamp holds in real time too. With `realtime` the same
        applies to the wall clock.
        """
        backend, dt, step, lower, upper = self.backend, self.dt, self.step, self.lower, self.upper
        previous = self.measured = start
        tick = self.t0 = backend.now()
        wall_tick = time.monotonic()
        sent = 0.0  # [s] run clock of this cycle's command
        mark = time.perf_counter()
        for k, t in enumerate(times.tolist()):
            target = targets[k]
            command = np.clip(target, lower, upper)
            self.position_clamps += command != target
            limited = np.clip(command, previous - step, previous + step)
            self.velocity_clamps += limited != command
            self.loop_time += time.perf_counter() - mark
            backend.command(limited)
            tick += dt
            now = backend.now()
            late = now > tick
            if late:
                tick = now + dt
            backend.wait_until(tick)
            if realtime:
                wall_tick += dt
                ahead = wall_tick - time.monotonic()
                if ahead > 0:
                    time.sleep(ahead)
                else:  # late on the wall clock (a simulation backend's clock never is)
                    late = True
                    wall_tick = time.monotonic()
            self.overruns += late
            if (k + 1) % self.window == 0:
                self._watch_overruns()
            reading = backend.read()
            mark = time.perf_counter()
            measured = self.measured = reading.position
            self.cycles, self.t_end = k + 1, reading.time
            error = np.abs(limited - measured)
            self.tracking.add(error)
            if record is not None:
                clock = reading.time - self.t0
                record.write(Cycle(k, t, sent, clock, limited, reading))
                sent = clock
            previous = limited
            self.watch.check(error, t)
            if progress is not None:
                progress.update(k + 1, t)
        self.loop_time += time.perf_counter() - mark

    def _watch_overruns(self) -> None:
        """Warn once, during the run, when more than OVERRUN_SHARE of the last second's cycles overran."""
        recent = self.overruns - self.window_start
        self.window_start = self.overruns
        if not self.overruns_warned and recent > OVERRUN_SHARE * self.window:
            self.overruns_warned = True
            logger.warning("%s", overrun_warning(recent, self.window).replace(" cycles", " cycles of the last second", 1))

    def summary(self, stopped: str, reason: str = "") -> RunSummary:
        return RunSummary(
            joint_names=self.names, rate=self.rate, cycles=self.cycles, planned_cycles=self.planned,
            duration=self.t_end - self.t0 if self.cycles else 0.0, rms_error=self.tracking.rms,
            max_error=self.tracking.max.copy(), position_clamps=self.position_clamps.copy(),
            velocity_clamps=self.velocity_clamps.copy(), overruns=self.overruns, stopped=stopped,
            reason=reason, backend_stats=stats_dict(getattr(self.backend, "stats", None)),
            loop_time=self.loop_time, prepare_time=self.prepare_time)

    def warn_clamps(self) -> None:
        for kind, counts in (("joint limits", self.position_clamps), ("max velocity", self.velocity_clamps)):
            if counts.any():
                listed = ", ".join(f"{self.names[i]} in {counts[i]} cycles" for i in np.flatnonzero(counts))
                logger.warning("commands clamped to the %s: %s", kind, listed)


def _check_targets(times: np.ndarray, targets: np.ndarray, names) -> None:
    bad = ~np.isfinite(targets)
    if bad.any():
        k, i = np.argwhere(bad)[0]
        raise PlanningError(f"IK gave no finite angle for joint {names[i]} at t = {times[k]:.3f} s; "
                            "check the trajectory there; nothing was moved")


class _Recording:
    """The sinks of one run: opened before the first command, fed every cycle, and closed on every
    way out with `summary` (set by `run` once it is known; else the loop's count so far)."""

    def __init__(self, sinks: list[RunSink], loop: _Cycles):
        self.sinks, self.loop = sinks, loop
        self.opened: list[RunSink] = []
        self.summary: RunSummary | None = None

    def open(self, start: RunStart) -> None:
        for sink in self.sinks:
            try:
                sink.open(start)
            except OSError as e:
                raise InputError(f"run log {sink.path}: cannot write it ({e.strerror or e}); give a writable "
                                 "path; nothing was moved") from e
            self.opened.append(sink)

    def write(self, cycle: Cycle) -> None:
        for sink in self.opened:
            sink.write(cycle)

    def close(self) -> None:
        """Close every opened sink, even after one fails; then raise the first failure."""
        summary = self.summary or self.loop.summary("error", "the run ended before its summary was made")
        failures = []
        for sink in reversed(self.opened):
            try:
                sink.close(summary)
            except Exception as e:  # noqa: BLE001 — the others must still be closed
                failures.append(e)
        if failures:
            raise failures[0]


def run(trajectory, arm, backend, *, rate: float = DEFAULT_RATE, log: str | Path | None = None,
        sinks: Sequence[RunSink] = (), realtime: bool = False, limits: SafetyLimits = SafetyLimits(),
        progress=None) -> RunSummary:
    """Execute `trajectory` on `backend` for `arm`; returns the RunSummary.

    trajectory: anything with `duration` [s] and `sample(t, clamp=True)` -> {group: (..., 4)}
    (armctl.trajectory.paths.Trajectory, armctl.planning.planner.Plan); arm: armctl.kinematics.arm.Arm; backend:
    an armctl.hardware Backend with the arm's joints, connected or not (run enters it as a
    context manager and closes it). rate [Hz]: cycle rate on the backend's clock; log: CSV run
    log path (armctl.control.runlog.RunLog); sinks: more recipients of every cycle
    (armctl.control.runlog.RunSink, e.g. the MCAP log and Rerun recording of armctl.views),
    opened before the first command and closed after the safe stop; realtime: also pace the cycles to the monotonic wall clock (a
    simulation otherwise runs as fast as it can); progress: an armctl.control.progress.Progress or None.

    Before any servo moves: InputError for a bad rate or a log that cannot be written,
    HardwareError for a backend of other joints, PlanningError when the first command would
    jump more than max_velocity / rate from the present position. During the run a tracking
    fault raises HardwareError (naming the joint, the error in degrees and how long); it,
    backend errors, KeyboardInterrupt and any other exception are raised after the safe stop
    (hold the measured position, torque policy, close) and carry the partial RunSummary as
    `.summary`.
    """
    if not (isinstance(rate, numbers.Real) and not isinstance(rate, bool) and math.isfinite(rate) and rate > 0):
        raise InputError(f"rate: expected a positive number of Hz, got {rate!r}")
    names = tuple(arm.joint_names)
    if tuple(backend.joint_names) != names:
        raise HardwareError(f"the backend's joints ({', '.join(backend.joint_names)}) are not the arm's "
                            f"({', '.join(names)}); build the backend from the same arm file")
    torque_off = arm.spec.torque_off_on_exit if limits.torque_off_on_exit is None else limits.torque_off_on_exit
    loop = _Cycles(arm, backend, rate, limits, names)
    times = cycle_times(trajectory.duration, rate)
    loop.planned = len(times)
    with contextlib.ExitStack() as stack:
        stack.enter_context(backend)
        present = np.asarray(backend.read().position, dtype=float)
        began = time.perf_counter()
        targets = solve_cycles(trajectory, arm, times, present)
        loop.prepare_time = time.perf_counter() - began
        _check_targets(times, targets, names)
        _check_start(np.clip(targets[0], loop.lower, loop.upper), present, loop.step, names, rate)
        chosen = ([RunLog(log)] if log is not None else []) + list(sinks)
        record = _Recording(chosen, loop) if chosen else None
        if record is not None:
            stack.callback(record.close)
            record.open(RunStart(names, float(rate), time.time(), times, targets, trajectory, backend))
        stopped = "completed"
        if progress is not None:
            progress.start(len(times), float(trajectory.duration))
        try:
            backend.enable()
            loop.execute(times, targets, present, record, progress, realtime)
        except BaseException as e:
            stopped, reason = _stop_reason(e)
            logger.info("run stopped after %d of %d cycles: %s", loop.cycles, len(times), reason)
            torque = _safe_stop(backend, loop.lower, loop.upper, loop.measured, torque_off, cause=e)
            e.summary = dataclasses.replace(loop.summary(stopped, reason), torque=torque)
            if record is not None:
                record.summary = e.summary
            raise
        finally:
            loop.warn_clamps()
            if progress is not None:
                progress.finish(stopped)
        if torque_off:
            backend.disable()  # at the end pose; with torque on the joints hold the last command
        summary = dataclasses.replace(loop.summary(stopped), torque="off" if torque_off else "held")
        if record is not None:
            record.summary = summary
        return summary
