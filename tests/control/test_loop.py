"""The control loop on the real MuJoCo model of armctl-4, driven by the real planner, and on
the project's virtual Dynamixel bus through the real dynamixel-sdk.

References are independent of the controller: MuJoCo's own inverse dynamics and the servo
model for the tracking error, closed-form easing for clamp counts, `Arm.ik` solved cycle by
cycle for the batch IK, the run log read back from disk.
"""

from __future__ import annotations

import io
import math
import os
import threading
import time
from pathlib import Path

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armctl import rotation
from armctl.config import find_arm, load_arm
from armctl.config.waypoints import load_waypoints
from armctl.control.loop import SafetyLimits, cycle_times, run, solve_cycles
from armctl.errors import HardwareError, InputError, PlanningError, ServoError
from armctl.hardware.dynamixel.backend import DynamixelBackend
from armctl.hardware.mujoco.backend import MujocoBackend
from armctl.scene.model import build_model, joint_qpos_indices
from armctl.emulator import VirtualBus
from armctl.scene.actuators import servo_dynamics
from armctl.kinematics.arm import Arm
from armctl.planning.planner import plan
from armctl.control.progress import BarProgress, PlainProgress, progress_for
from armctl.control.runlog import log_columns, read_run_log
from armctl.trajectory.paths import OrientationPath, Trajectory

WAVE = Path(__file__).resolve().parents[2] / "configs" / "waypoints" / "wave.yaml"
RATE = 100.0
DT = 1.0 / RATE


@pytest.fixture(scope="module")
def spec():
    return load_arm(find_arm("armctl-4"))


@pytest.fixture(scope="module")
def arm(spec):
    return Arm.from_config(spec)


@pytest.fixture(scope="module")
def wave(arm):
    return plan(load_waypoints(WAVE), arm)


@pytest.fixture(scope="module")
def wave_run(tmp_path_factory, spec, arm, wave):
    """The wave demo run once in simulation with a log: (summary, log read back)."""
    path = tmp_path_factory.mktemp("wave") / "wave.csv"
    summary = run(wave, arm, MujocoBackend(spec), rate=RATE, log=path)
    return summary, read_run_log(path)


def connected(spec) -> MujocoBackend:
    backend = MujocoBackend(spec)
    backend.connect()
    return backend


def assert_torque_off(model, data):
    """Every actuator disabled and exerting exactly 0 (MuJoCo recomputes the forces)."""
    mujoco.mj_forward(model, data)
    assert np.all(data.actuator_force == 0.0)
    assert all(model.opt.disableactuator >> int(g) & 1 for g in model.actuator_group)


def yaw_trajectory(angle_deg: float, duration: float, easing: str) -> Trajectory:
    """The shoulder turning about z from 0 to `angle_deg`, the elbow straight (groups' local frames)."""
    times = [0.0, duration]
    shoulder = rotation.from_axis_angle([0, 0, 1], np.radians([0.0, angle_deg]))
    elbow = np.array([[1.0, 0, 0, 0], [1.0, 0, 0, 0]])
    return Trajectory({"shoulder": OrientationPath(times, shoulder, easing=easing),
                       "elbow": OrientationPath(times, elbow)})


# -- a normal run ------------------------------------------------------------------------


def test_log_has_the_columns_and_one_row_per_cycle(wave_run, arm, wave):
    summary, logged = wave_run
    times = cycle_times(wave.duration, RATE)
    assert logged.joint_names == arm.joint_names
    assert summary.stopped == "completed" and summary.reason == ""
    assert summary.cycles == summary.planned_cycles == len(times) == len(logged.t)
    np.testing.assert_allclose(logged.t, times, atol=1e-6)
    assert times[-1] == wave.duration and np.all(np.diff(times[:-1]) == pytest.approx(DT))
    assert summary.duration == pytest.approx(len(times) * DT)
    assert summary.overruns == 0  # simulation time waits for the loop
    assert summary.clamps == dict.fromkeys(arm.joint_names, 0)  # plan() kept the limits


def test_the_log_header_is_exact(tmp_path, spec, arm):
    path = tmp_path / "short.csv"
    run(yaw_trajectory(5.0, 0.05, "minimum-jerk"), arm, MujocoBackend(spec), log=path)
    header = path.read_text().splitlines()[0]
    assert header == ",".join(log_columns(arm.joint_names))
    assert header.startswith("t [s],shoulder_yaw_cmd [rad],shoulder_yaw_meas [rad],shoulder_pitch_cmd [rad],")


def test_rms_tracking_error_is_within_the_servo_model_bound(wave_run, spec):
    """Bound from the servo model: the position servo holds kp·e = τ, so following the
    commanded path needs e = (|τ_inverse| + frictionloss) / kp, τ_inverse from MuJoCo's
    inverse dynamics of the commanded path (gravity, damping b = τs/ω0, inertia, armature);
    the reading comes one period after its command, adding at most |q̇|·dt. The RMS of the
    measured error must not exceed the RMS of that prediction."""
    summary, logged = wave_run
    model = build_model(spec)
    model.dof_frictionloss[:] = 0.0  # added as its own term below
    data = mujoco.MjData(model)
    index = joint_qpos_indices(model, spec)
    q = logged.command
    qd = np.gradient(q, DT, axis=0)
    qdd = np.gradient(qd, DT, axis=0)
    torque = np.empty_like(q)
    for k in range(len(q)):
        data.qpos[index], data.qvel[index], data.qacc[index] = q[k], qd[k], qdd[k]
        mujoco.mj_inverse(model, data)
        torque[k] = data.qfrc_inverse[index]
    servos = [servo_dynamics(j.servo.model) for j in spec.joints]
    kp = np.array([s.kp for s in servos])
    friction = np.array([s.frictionloss for s in servos])
    predicted = (np.abs(torque) + friction) / kp + np.abs(qd) * DT
    bound = np.sqrt(np.mean(predicted ** 2, axis=0))
    measured = np.abs(logged.command - logged.measured)
    np.testing.assert_allclose(summary.rms_error, np.sqrt(np.mean(measured ** 2, axis=0)), rtol=1e-9)
    np.testing.assert_allclose(summary.max_error, measured.max(axis=0), rtol=1e-9)
    assert np.all(summary.rms_error <= bound), (np.degrees(summary.rms_error), np.degrees(bound))
    assert np.all(summary.rms_error > 0.1 * bound)  # the servo lags: the loop does read it back


def test_no_command_outside_the_limits_or_faster_than_max_velocity(wave_run, arm):
    _, logged = wave_run
    assert np.all(logged.command >= arm.lower) and np.all(logged.command <= arm.upper)
    start = np.zeros(len(arm.joints))  # MujocoBackend starts at zero angles
    steps = np.abs(np.diff(np.vstack([start, logged.command]), axis=0))
    assert np.all(steps <= arm.max_velocity * DT * (1 + 1e-12))


def test_batch_ik_equals_ik_solved_cycle_by_cycle(arm, wave):
    """The wave passes 8° from the shoulder's gimbal lock: continuity matters there."""
    times = cycle_times(wave.duration, RATE)
    start = np.zeros(len(arm.joints))
    batch = solve_cycles(wave, arm, times, start)
    previous = start
    for k in range(0, len(times), 7):
        sample = wave.sample(times[k])
        single = arm.ik(sample, previous if k == 0 else batch[k - 1], check_limits=False,
                        sequence=False).angles
        np.testing.assert_allclose(single, batch[k], atol=1e-9)
    assert np.max(np.abs(np.diff(batch, axis=0))) < arm.max_velocity[0] * DT  # no branch jumps
    np.testing.assert_array_equal(solve_cycles(wave, arm, times, start, chunk=97), batch)  # across batches


def test_torque_is_off_after_a_completed_run(spec, arm):
    backend = connected(spec)
    model, data = backend.model, backend.data
    summary = run(yaw_trajectory(10.0, 0.3, "minimum-jerk"), arm, backend)
    assert summary.stopped == "completed"
    assert_torque_off(model, data)


# -- clamps ------------------------------------------------------------------------------


def test_a_trajectory_too_fast_is_rate_limited_and_every_clamp_counted(tmp_path, spec, arm):
    # 90° of yaw in 0.2 s at constant speed is 7.9 rad/s; the joint may do 3.14 rad/s
    path = tmp_path / "fast.csv"
    summary = run(yaw_trajectory(90.0, 0.2, "linear"), arm, MujocoBackend(spec), log=path)
    logged = read_run_log(path)
    step = arm.max_velocity[0] * DT
    # cycle 0 asks for the start itself; cycles 1..20 ask for more than one step each
    assert summary.velocity_clamps.tolist() == [20, 0, 0, 0]
    assert summary.position_clamps.tolist() == [0, 0, 0, 0]
    np.testing.assert_allclose(logged.command[:, 0], np.arange(21) * step, rtol=1e-12, atol=1e-15)
    assert "0/20" in summary.render().splitlines()[2]


def test_a_target_beyond_a_limit_is_clamped_and_counted(tmp_path, spec, arm):
    # 170° of yaw in 3 s, minimum-jerk: beyond the +150° limit near the end
    duration, angle = 3.0, math.radians(170.0)
    path = tmp_path / "far.csv"
    summary = run(yaw_trajectory(170.0, duration, "minimum-jerk"), arm, MujocoBackend(spec), log=path)
    times = cycle_times(duration, RATE)
    tau = times / duration
    beyond = int(np.sum(angle * (10 * tau**3 - 15 * tau**4 + 6 * tau**5) > arm.upper[0]))
    assert beyond > 10
    assert summary.position_clamps.tolist() == [beyond, 0, 0, 0]
    assert summary.velocity_clamps.tolist() == [0, 0, 0, 0]
    logged = read_run_log(path)
    assert logged.command[:, 0].max() == arm.upper[0]
    assert np.sum(logged.command[:, 0] == arm.upper[0]) == beyond


@settings(max_examples=40)  # derandomized, no deadline: the project profile (conftest.py)
@given(angle=st.floats(-179.0, 179.0) | st.floats(151.0, 179.0), duration=st.floats(0.03, 2.0), rate=st.sampled_from([50.0, 100.0, 400.0]))
def test_commands_stay_in_the_limits_and_the_clamps_match_the_demand(tmp_path_factory, spec, arm, angle, duration,
                                                                      rate):
    path = tmp_path_factory.mktemp("prop") / "run.csv"
    summary = run(yaw_trajectory(angle, duration, "linear"), arm, MujocoBackend(spec), rate=rate, log=path)
    yaw = read_run_log(path).command[:, 0]
    step = arm.max_velocity[0] / rate
    assert np.all((arm.lower[0] <= yaw) & (yaw <= arm.upper[0]))
    assert np.all(np.abs(np.diff(np.concatenate([[0.0], yaw]))) <= step * (1 + 1e-12))
    # closed form: a slerp about z at constant speed (|angle| < 180°, so the short way is this way)
    speed, reach = math.radians(abs(angle)) / duration, math.radians(abs(angle))
    cycles_moving = len(cycle_times(duration, rate)) - 1
    too_fast = speed > arm.max_velocity[0] * (1 + 1e-9) and cycles_moving >= 1
    assert (summary.velocity_clamps[0] > 0) == too_fast
    if not too_fast:  # (rate-limited, the command may never get to a limit)
        assert (summary.position_clamps[0] > 0) == (reach > arm.upper[0])
    assert summary.clamps["shoulder_pitch"] == summary.clamps["elbow_pitch"] == 0


# -- faults and Ctrl-C --------------------------------------------------------------------


def test_a_weak_servo_is_a_tracking_fault_naming_the_joint(tmp_path, spec, arm, wave):
    backend = connected(spec)
    backend.set_force_limit("shoulder_pitch", 0.02)  # [N m]: it cannot hold the arm up
    model, data = backend.model, backend.data
    path = tmp_path / "fault.csv"
    with pytest.raises(HardwareError, match=r"^tracking fault on joint shoulder_pitch: \|command - measured\| = "
                                            r"\d+\.\d deg, beyond 15\.0 deg for 0\.2\d\d s \(limit 0\.2 s\); "
                                            r"motion stopped$") as caught:
        run(wave, arm, backend, log=path)
    summary = caught.value.summary
    assert summary.stopped == "fault" and summary.reason == str(caught.value)
    assert 0 < summary.cycles < summary.planned_cycles
    logged = read_run_log(path)
    assert len(logged.t) == summary.cycles  # complete up to the fault
    error = np.degrees(np.abs(logged.command - logged.measured))
    assert np.all(error[-20:, 1] > 15.0)  # beyond the bound for the last 0.2 s
    assert np.all(error[:, [0, 2, 3]] < 15.0)
    assert_torque_off(model, data)


def test_an_obstacle_is_a_tracking_fault_naming_the_blocked_joint(tmp_path, spec, arm, wave):
    backend = connected(spec)
    backend.block_joint("elbow_pitch", -0.2, 0.2)  # [rad]: a hard stop at -11.5°; the wave bends to -60°
    path = tmp_path / "blocked.csv"
    with pytest.raises(HardwareError, match=r"^tracking fault on joint elbow_pitch: ") as caught:
        run(wave, arm, backend, log=path)
    summary = caught.value.summary
    logged = read_run_log(path)
    error = np.abs(logged.command - logged.measured)
    first_beyond = int(np.argmax(error[:, 3] > math.radians(15.0)))
    # the fault comes tracking_time (0.2 s = 20 cycles) after the error first passes the bound
    assert summary.cycles - 1 - first_beyond == 20
    assert np.all(error[first_beyond:, 3] > math.radians(15.0))
    assert np.all(logged.measured[:, 3] > -0.2 - 0.01)  # the stop held
    assert summary.max_error[:3].max() < math.radians(15.0)


def test_a_tight_tracking_bound_trips_on_the_healthy_arm(spec, arm, wave):
    limits = SafetyLimits(tracking_error=math.radians(2.0), tracking_time=0.05)
    with pytest.raises(HardwareError, match=r"tracking fault on joint shoulder_\w+: .* beyond 2\.0 deg for "
                                            r"0\.05\d s \(limit 0\.05 s\)") as caught:
        run(wave, arm, MujocoBackend(spec), limits=limits)
    assert caught.value.summary.max_error.max() > math.radians(2.0)


class InterruptAt:
    """A progress display that presses Ctrl-C at cycle `cycle` and remembers what it saw."""

    def __init__(self, cycle: int):
        self.cycle = cycle
        self.started = None
        self.seen = 0
        self.stopped = None

    def start(self, cycles: int, duration: float) -> None:
        self.started = (cycles, duration)

    def update(self, cycle: int, t: float) -> None:
        self.seen = cycle
        if cycle == self.cycle:
            raise KeyboardInterrupt

    def finish(self, stopped: str) -> None:
        self.stopped = stopped


def test_ctrl_c_stops_holding_turns_torque_off_and_leaves_a_complete_log(tmp_path, spec, arm, wave):
    backend = connected(spec)
    model, data = backend.model, backend.data
    index, actuators = joint_qpos_indices(model, spec), [model.actuator(n).id for n in spec.joint_names]
    path = tmp_path / "interrupted.csv"
    progress = InterruptAt(150)
    with pytest.raises(KeyboardInterrupt) as caught:
        run(wave, arm, backend, log=path, progress=progress)
    summary = caught.value.summary
    assert (summary.stopped, summary.reason, summary.cycles) == ("interrupted", "Ctrl-C", 150)
    assert progress.started == (len(cycle_times(wave.duration, RATE)), wave.duration)
    assert progress.stopped == "interrupted"
    assert len(read_run_log(path).t) == 150
    # the last command is the measured position (hold), then torque off
    np.testing.assert_array_equal(data.ctrl[actuators], data.qpos[index])
    assert data.time == pytest.approx(150 * DT)
    assert_torque_off(model, data)


def test_a_servo_error_on_the_virtual_bus_stops_the_run_on_the_wall_clock(tmp_path, spec, arm, caplog):
    """The Dynamixel path end to end: real dynamixel-sdk, the project's virtual bus on a pty,
    the monotonic clock. Servo 2 raises its overload bit once the run has logged 20 cycles
    (a thread watches the log: however slow the machine, the fault comes mid-run)."""
    path = tmp_path / "servo-error.csv"
    with VirtualBus(spec) as bus:
        backend = DynamixelBackend(spec, bus.port)

        def overload_mid_run():
            for _ in range(2000):  # a bound on polls, not a timing assertion
                if path.exists() and path.read_text().count("\n") > 20:
                    bus.raise_error(2, 5)
                    return
                time.sleep(0.01)

        watcher = threading.Thread(target=overload_mid_run, daemon=True)
        watcher.start()
        with pytest.raises(ServoError, match=r"servo 2 \(shoulder_pitch\): hardware error: overload") as caught:
            run(yaw_trajectory(20.0, 2.0, "minimum-jerk"), arm, backend, log=path)
        watcher.join(timeout=30)
        torque = [bus.servo(i).get("Torque_Enable") for i in spec.servo_ids]
    summary = caught.value.summary
    assert summary.stopped == "fault" and summary.reason.startswith("servo 2 (shoulder_pitch)")
    assert 0 < summary.cycles < summary.planned_cycles
    assert len(read_run_log(path).t) == summary.cycles
    assert torque == [0, 0, 0, 0]
    assert summary.torque == "off"  # every servo acknowledged it, the one in error too
    # the hardware error is said once (by the error itself), not again by the safe stop's read
    assert not [r for r in caplog.records if "overload" in r.getMessage()], caplog.text
    assert "transactions" in summary.backend_stats  # the bus counters reach the summary


@pytest.mark.parametrize("torque_off, expected", [(False, 1), (True, 0), (None, 0)])
def test_the_torque_policy_applies_at_the_end_of_a_run_on_servos(spec, arm, torque_off, expected):
    """The backend is told to hold on close, so what the servos end with is run's doing;
    None takes the arm file's `torque_off_on_exit: true`."""
    with VirtualBus(spec) as bus:
        backend = DynamixelBackend(spec, bus.port, hold_on_close=True)
        summary = run(yaw_trajectory(5.0, 0.2, "minimum-jerk"), arm, backend,
                      limits=SafetyLimits(torque_off_on_exit=torque_off))
        torque = [bus.servo(i).get("Torque_Enable") for i in spec.servo_ids]
    assert summary.stopped == "completed"
    assert torque == [expected] * 4


def test_the_library_prints_nothing(capsys, spec, arm):
    run(yaw_trajectory(5.0, 0.2, "minimum-jerk"), arm, MujocoBackend(spec))
    assert capsys.readouterr() == ("", "")


# -- refused before anything moves ---------------------------------------------------------


def test_a_start_away_from_the_present_position_is_refused_and_nothing_moves(tmp_path, spec, arm, wave):
    backend = connected(spec)
    backend.set_positions(np.radians([30.0, 0.0, 0.0, 0.0]))
    model, data = backend.model, backend.data
    path = tmp_path / "never.csv"
    with pytest.raises(PlanningError, match=r"^the trajectory starts away from the arm's present position: "
                                            r"the first command would jump shoulder_yaw by 30\.00 deg "
                                            r"\(one cycle at 100 Hz allows 1\.80 deg\); plan from the present "
                                            r"position \(plan\(\.\.\., start=present angles\) begins with a "
                                            r"move there\); nothing was moved$"):
        run(wave, arm, backend, log=path)
    assert data.time == 0.0 and not path.exists()
    assert_torque_off(model, data)


def test_a_log_that_cannot_be_written_is_refused_before_anything_moves(tmp_path, spec, arm, wave):
    backend = connected(spec)
    model, data = backend.model, backend.data
    path = tmp_path / "no such directory" / "run.csv"
    with pytest.raises(InputError, match=r"^run log .*/no such directory/run\.csv: cannot write it \(No such file "
                                         r"or directory\); give a writable path; nothing was moved$"):
        run(wave, arm, backend, log=path)
    assert data.time == 0.0
    assert_torque_off(model, data)


def test_a_plan_from_the_present_position_runs(tmp_path, spec, arm):
    backend = connected(spec)
    present = np.radians([30.0, -20.0, 10.0, 40.0])
    backend.set_positions(present)
    planned = plan(load_waypoints(WAVE), arm, start=present)  # as `armctl run` does: a lead-in first
    path = tmp_path / "lead-in.csv"
    summary = run(planned, arm, backend, log=path)
    assert summary.stopped == "completed" and summary.clamps == dict.fromkeys(arm.joint_names, 0)
    np.testing.assert_allclose(read_run_log(path).command[0], present, atol=1e-9)


def test_a_backend_for_another_arm_is_refused(arm, wave):
    other = load_arm(find_arm("armctl-6"))
    with pytest.raises(HardwareError, match=r"the backend's joints \(.*\) are not the arm's \(shoulder_yaw, "
                                            r"shoulder_pitch, shoulder_roll, elbow_pitch\)"):
        run(wave, arm, MujocoBackend(other))


@pytest.mark.parametrize("rate", [0, -5.0, math.inf, math.nan, "100", True])
def test_a_bad_rate_is_refused(spec, arm, wave, rate):
    with pytest.raises(InputError, match=r"rate: expected a positive number of Hz, got"):
        run(wave, arm, MujocoBackend(spec), rate=rate)


def test_safety_limits_are_checked():
    with pytest.raises(InputError, match=r"SafetyLimits.tracking_error: expected a positive angle \[rad\], "
                                         r"got -1"):
        SafetyLimits(tracking_error=-1)
    with pytest.raises(InputError, match=r"SafetyLimits.tracking_time: expected a time >= 0 s, got nan"):
        SafetyLimits(tracking_time=math.nan)


# -- pacing, rates and progress ------------------------------------------------------------


def test_realtime_paces_the_simulation_to_the_wall_clock(spec, arm):
    began = time.monotonic()
    summary = run(yaw_trajectory(5.0, 0.25, "minimum-jerk"), arm, MujocoBackend(spec), realtime=True)
    assert time.monotonic() - began >= 0.25
    assert summary.cycles == 26


def test_cycle_times_end_on_the_duration():
    np.testing.assert_allclose(cycle_times(0.035, 100.0), [0.0, 0.01, 0.02, 0.03, 0.035])
    np.testing.assert_allclose(cycle_times(0.03, 100.0), [0.0, 0.01, 0.02, 0.03])
    np.testing.assert_allclose(cycle_times(0.0, 100.0), [0.0])


def test_a_1khz_run_logs_every_millisecond(tmp_path, spec, arm):
    path = tmp_path / "fast.csv"
    summary = run(yaw_trajectory(20.0, 0.5, "minimum-jerk"), arm, MujocoBackend(spec), rate=1000.0, log=path)
    logged = read_run_log(path)
    assert summary.cycles == len(logged.t) == 501
    np.testing.assert_allclose(np.diff(logged.t), 1e-3, atol=2e-6)


def test_plain_progress_prints_every_tenth(spec, arm, wave):
    stream = io.StringIO()
    run(wave, arm, MujocoBackend(spec), progress=PlainProgress(stream, interval=1e9))
    lines = stream.getvalue().splitlines()
    cycles = len(cycle_times(wave.duration, RATE))
    assert lines[0] == f"run: {cycles} cycles, {wave.duration:.2f} s"
    assert [line.split()[1] for line in lines[1:-1]] == [f"{p}%" for p in range(10, 101, 10)]
    assert lines[-1] == "run: completed"


def test_plain_progress_checks_its_settings():
    with pytest.raises(InputError, match=r"PlainProgress: expected 0 < fraction <= 1 and interval > 0, got 0, 5"):
        PlainProgress(io.StringIO(), fraction=0, interval=5)


def test_progress_is_a_bar_on_a_terminal_and_lines_otherwise():
    assert isinstance(progress_for(io.StringIO(), 10.0), PlainProgress)
    assert progress_for(io.StringIO(), 1.0) is None  # short runs show nothing
    leader, follower = os.openpty()
    with os.fdopen(follower, "w") as terminal:
        assert isinstance(progress_for(terminal, 10.0), BarProgress)
    os.close(leader)


def test_the_bar_ends_at_the_run_end(spec, arm, wave):
    stream = io.StringIO()
    run(wave, arm, MujocoBackend(spec), progress=BarProgress(stream))
    text = stream.getvalue()
    assert f"{wave.duration:.2f}/{wave.duration:.2f} s" in text and text.endswith("run: completed\n")
