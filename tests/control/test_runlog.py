"""The run log (CSV written row by row) and the run summary."""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import numpy as np
import pytest

from armctl.errors import InputError, ShapeError
from armctl.control.runlog import (Cycle, RunLog, RunStart, RunSummary, TrackingStats, log_columns, read_run_log,
                                   stats_dict)
from armctl.hardware.backend import JointState

NAMES = ("shoulder_yaw", "elbow_pitch")


def start(names=NAMES) -> RunStart:
    return RunStart(names, 100.0, 0.0, np.zeros(0), np.zeros((0, len(names))), None, None)


def cycle(k: int, command, measured) -> Cycle:
    reading = JointState(k * 0.01, np.asarray(measured), np.zeros(2), np.zeros(2))
    return Cycle(k, k * 0.01, k * 0.01, (k + 1) * 0.01, np.asarray(command), reading)


def test_columns_are_t_then_cmd_and_meas_per_joint_with_their_units():
    assert log_columns(NAMES) == ["t [s]", "shoulder_yaw_cmd [rad]", "shoulder_yaw_meas [rad]",
                                  "elbow_pitch_cmd [rad]", "elbow_pitch_meas [rad]"]


def test_pandas_and_numpy_read_the_header_as_it_is(tmp_path):
    """The units sit in the column names, so the readers people use need no option (docs/run-logs.md)."""
    path = tmp_path / "run.csv"
    log = RunLog(path)
    log.open(start())
    log.write(cycle(0, [0.1, 0.2], [0.3, 0.4]))
    log.close()
    table = np.genfromtxt(path, delimiter=",", names=True)
    assert table.dtype.names == ("t_s", "shoulder_yaw_cmd_rad", "shoulder_yaw_meas_rad", "elbow_pitch_cmd_rad",
                                 "elbow_pitch_meas_rad") and table["elbow_pitch_meas_rad"] == 0.4
    try:
        import pandas
    except ModuleNotFoundError:  # not a dependency of armctl's tests; checked where it is installed
        return
    frame = pandas.read_csv(path)
    assert list(frame.columns) == log_columns(NAMES) and frame["elbow_pitch_meas [rad]"][0] == 0.4


def test_rows_round_trip_exactly_and_are_on_disk_before_close(tmp_path):
    rng = np.random.default_rng(4)
    command, measured = rng.normal(size=(5, 2)), rng.normal(size=(5, 2))
    path = tmp_path / "run.csv"
    log = RunLog(path)
    log.open(start())
    for k in range(5):
        log.write(cycle(k, command[k], measured[k]))
        # flushed every row: another reader sees it while the log is still open
        assert len(path.read_text().splitlines()) == k + 2
    log.close()
    back = read_run_log(path)
    assert back.joint_names == NAMES
    np.testing.assert_allclose(back.t, np.arange(5) * 0.01, atol=1e-6)
    np.testing.assert_array_equal(back.command, command)  # repr of a float round-trips exactly
    np.testing.assert_array_equal(back.measured, measured)
    assert log.cycles == 5


def test_an_empty_log_has_its_header_and_no_rows(tmp_path):
    path = tmp_path / "run.csv"
    log = RunLog(path)
    log.open(start())
    log.close()
    back = read_run_log(path)
    assert back.command.shape == (0, 2) and back.t.shape == (0,)


def test_a_file_that_is_not_a_run_log_is_refused(tmp_path):
    path = tmp_path / "other.csv"
    path.write_text("time,a,b\n0,1,2\n")
    with pytest.raises(ShapeError, match=r"expected the columns t \[s\], <joint>_cmd \[rad\], <joint>_meas \[rad\], \.\.\.; "
                                         r"got \['time', 'a', 'b'\]"):
        read_run_log(path)


def test_tracking_stats_match_numpy():
    rng = np.random.default_rng(7)
    errors = np.abs(rng.normal(size=(50, 3)))
    stats = TrackingStats(3)
    for e in errors:
        stats.add(e)
    np.testing.assert_allclose(stats.rms, np.sqrt(np.mean(errors ** 2, axis=0)), rtol=1e-12)
    np.testing.assert_array_equal(stats.max, errors.max(axis=0))
    assert stats.count == 50


def test_stats_of_every_kind_of_object_become_a_dict():
    class Counts(NamedTuple):
        retries: int
        timeouts: int

    @dataclasses.dataclass
    class More:
        retries: int

    class Plain:
        def __init__(self):
            self.retries = 3
            self._private = 1

    assert stats_dict(Counts(2, 1)) == {"retries": 2, "timeouts": 1}
    assert stats_dict(More(5)) == {"retries": 5}
    assert stats_dict({"retries": 1}) == {"retries": 1}
    assert stats_dict(Plain()) == {"retries": 3}
    assert stats_dict(None) == {}


def _summary(**changes) -> RunSummary:
    values = dict(joint_names=NAMES, rate=100.0, cycles=250, planned_cycles=301, duration=2.5,
                  rms_error=np.radians([0.5, 1.25]), max_error=np.radians([2.0, 3.5]),
                  position_clamps=np.array([0, 4]), velocity_clamps=np.array([7, 0]), overruns=1,
                  stopped="fault", reason="tracking fault on joint elbow_pitch", backend_stats={"retries": 2},
                  loop_time=250 * 40e-6, prepare_time=0.012)
    values.update(changes)
    return RunSummary(**values)


def test_summary_renders_every_number_for_people():
    text = _summary().render()
    lines = text.splitlines()
    assert lines[0] == ("fault: 250 of 301 cycles at 100 Hz, 2.500 s, 1 overrun "
                        "(tracking fault on joint elbow_pitch)")
    assert lines[1].split() == ["joint", "rms", "err", "[deg]", "max", "err", "[deg]", "clamps", "pos/vel"]
    assert lines[2].split() == ["shoulder_yaw", "0.500", "2.000", "0/7"]
    assert lines[3].split() == ["elbow_pitch", "1.250", "3.500", "4/0"]
    assert lines[4] == "backend: 2 retries"
    assert lines[5] == "loop overhead: 40.0 us/cycle (+ 12.0 ms to prepare)"


def test_summary_totals_clamps_per_joint_and_overhead_per_cycle():
    summary = _summary()
    assert summary.clamps == {"shoulder_yaw": 7, "elbow_pitch": 4}
    assert summary.overhead_per_cycle == pytest.approx(40e-6)
    assert math.isnan(_summary(cycles=0).overhead_per_cycle)


def test_summary_arrays_are_checked_and_frozen():
    with pytest.raises(ShapeError, match=r"RunSummary.max_error: expected shape \(2,\), got \(3,\)"):
        _summary(max_error=np.zeros(3))
    with pytest.raises(InputError, match="RunSummary.stopped: expected one of completed, fault, "
                                         "interrupted, error, got 'done'"):
        _summary(stopped="done")
    with pytest.raises(ValueError, match="read-only"):
        _summary().rms_error[0] = 1.0
