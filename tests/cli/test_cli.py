"""The `armctl` command line end to end, in subprocesses: exit codes, messages, run logs."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from armctl import __version__
from armctl.config import load_arm
from armctl.config.waypoints import load_waypoints
from armctl.scene.actuators import servo_dynamics
from armctl.control.runlog import read_run_log

from conftest import armctl_here

REPO = Path(__file__).resolve().parents[2]
DEMOS = sorted((REPO / "configs" / "waypoints").glob("*.yaml"))
RATE = 100.0


def armctl(*args: str, timeout: float = 120, cwd: Path = REPO) -> subprocess.CompletedProcess:
    """`armctl ARGS` as `python -m armctl`, the same program as the console script."""
    return subprocess.run([sys.executable, "-m", "armctl", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=cwd, stdin=subprocess.DEVNULL)


def test_version_and_help():
    result = armctl("--version")
    assert result.returncode == 0 and result.stdout.strip() == f"armctl {__version__}"
    result = armctl("--help")
    assert result.returncode == 0
    for command in ("run", "plan", "check", "scan", "emulate"):
        assert command in result.stdout


@pytest.mark.parametrize("demo", DEMOS, ids=[p.stem for p in DEMOS])
def test_every_demo_runs_in_simulation_within_limits_and_tracks(demo, tmp_path):
    log = tmp_path / "run.csv"
    result = armctl_here("run", str(demo), "--log", str(log))
    assert result.returncode == 0, result.stderr
    assert "completed:" in result.stdout
    spec = load_arm(load_waypoints(demo).arm)
    run = read_run_log(log)
    assert run.joint_names == spec.joint_names
    cycles = int(result.stdout.split("completed: ")[1].split(" of ")[0])
    assert len(run.t) == cycles > 0
    steps = np.diff(run.t)  # one cycle per period; the last one ends exactly at the plan's end
    np.testing.assert_allclose(steps[:-1], 1.0 / RATE, atol=1e-6)
    assert 0 < steps[-1] <= 1.0 / RATE + 1e-6
    limits = np.array([j.limits for j in spec.joints])
    assert np.all(run.command >= limits[:, 0]) and np.all(run.command <= limits[:, 1])
    # the simulated joints too (MuJoCo's joint limits are soft: a fraction of a degree of give)
    give = math.radians(0.5)
    assert np.all(run.measured >= limits[:, 0] - give) and np.all(run.measured <= limits[:, 1] + give)
    command_speed = np.abs(np.diff(run.command, axis=0)) * RATE
    max_velocity = np.array([j.max_velocity for j in spec.joints])
    assert np.all(command_speed <= max_velocity * (1 + 1e-9))
    # The tracking error the servo model explains: a position servo with gain kp = tau_s / e_sat and
    # damping b = tau_s / w0 follows a ramp of speed v with the lag b v / kp = v e_sat / w0; the log
    # reads each position one period after its command, which adds v / rate. Allow 50 % for the
    # accelerations, and 1° for the sag under gravity (tau_g / kp is a fraction of a degree here).
    error = np.abs(run.command - run.measured)
    rms_error = np.sqrt(np.mean(error ** 2, axis=0))
    for j, joint in enumerate(spec.joints):
        servo = servo_dynamics(joint.servo.model)
        lag = servo.damping / servo.kp + 1.0 / RATE  # [s] = e_sat / w0 + one period
        rms_speed = np.sqrt(np.mean(command_speed[:, j] ** 2))
        bound = 1.5 * lag * rms_speed + math.radians(1.0)
        assert rms_error[j] <= bound, (joint.name, math.degrees(rms_error[j]), math.degrees(bound))


BROKEN = [
    ("  - shoulder: {quat: [1, 0, 0]}\n",
     "w.yaml:4: waypoints[0].shoulder.quat: expected 4 numbers, got 3"),
    ("  - shoulder: {quat: [0, 0, 0, 0]}\n",
     "w.yaml:4: waypoints[0].shoulder.quat: expected a non-zero quaternion (w, x, y, z), got [0, 0, 0, 0]"),
    ("  - shoulder: {quat: [.nan, 0, 0, 1]}\n",
     "w.yaml:4: waypoints[0].shoulder.quat[0]: expected a finite number, got nan"),
    ("  - time: 2\n    elbow: {angle: 10}\n  - time: 1\n    elbow: {angle: 20}\n",
     "w.yaml:6: waypoints[1].time: time 1 s goes backwards (the previous waypoint is at 2 s or later)"),
    ("  - shoulder: {euler: [0, 130, 0], seq: ZYX}\n",
     'w.yaml:4: waypoints[0] "#0": joint shoulder_pitch: 130.0° is outside its limits [-110.0°, 110.0°]'),
    ("  - elbow: {axis_angle: {axis: [1, 0, 0], angle: 20}}\n",
     'w.yaml:4: waypoints[0] "#0": elbow: the 1-joint elbow cannot reach this orientation: it misses it by '
     "20.00° (tolerance 1.00°)"),
    ("  - tool: [0.6, 0, 0.1]\n",
     'w.yaml:4: waypoints[0] "#0": tool target unreachable: arm armctl-4: point [0.6, 0.0, 0.1] is '),
]


@pytest.mark.parametrize("body, message", BROKEN, ids=[f"broken{i}" for i in range(len(BROKEN))])
def test_broken_waypoint_files_exit_2_before_any_backend(tmp_path, body, message):
    path = tmp_path / "w.yaml"
    path.write_text(f"arm: armctl-4\nunits: deg\nwaypoints:\n{body}")
    # a port that does not exist: had the backend been built and connected, the error would be
    # about the port (exit 1), not the file
    result = armctl_here("run", str(path), "--port", str(tmp_path / "no-such-port"), "--log", str(tmp_path / "l.csv"))
    assert result.returncode == 2, (result.stdout, result.stderr)
    assert result.stderr.replace(str(tmp_path) + "/", "").startswith(message), result.stderr
    assert "Traceback" not in result.stderr
    assert not (tmp_path / "l.csv").exists()


def test_a_weak_servo_is_a_fault_naming_the_joint_with_a_complete_log(tmp_path):
    log = tmp_path / "run.csv"
    result = armctl_here("run", "wave", "--log", str(log), "--sim-weak-joint", "shoulder_pitch=0.05")
    assert result.returncode == 1, result.stderr
    assert "armctl: fault: tracking fault on joint shoulder_pitch" in result.stderr
    assert "armctl: motion stopped; torque off" in result.stderr
    cycles = int(result.stdout.split("fault: ")[1].split(" of ")[0])
    run = read_run_log(log)
    assert len(run.t) == cycles and 0 < cycles < 300
    assert math.degrees(abs(run.command[-1, 1] - run.measured[-1, 1])) > 15.0


def test_an_obstacle_is_a_fault_naming_the_joint(tmp_path):
    result = armctl_here("run", "wave", "--sim-block-joint", "shoulder_yaw=-5:5")
    assert result.returncode == 1
    assert "armctl: fault: tracking fault on joint shoulder_yaw" in result.stderr


def test_ctrl_c_stops_cleanly_with_a_complete_log(tmp_path):
    log = tmp_path / "run.csv"
    process = subprocess.Popen([sys.executable, "-m", "armctl", "run", "wave", "--realtime", "--log", str(log)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO,
                               stdin=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:  # wait until the run is well under way (real time)
            if log.exists() and log.read_text().count("\n") > 80:
                break
            time.sleep(0.05)
        process.send_signal(signal.SIGINT)
        out, err = process.communicate(timeout=60)
    finally:
        process.kill()
    assert process.returncode == 1, err
    assert "interrupted (Ctrl-C): motion stopped" in err
    assert "Traceback" not in err
    run = read_run_log(log)  # every row whole: the log was flushed up to the stop
    assert 80 <= len(run.t) < 1100
    cycles = int(out.split("interrupted: ")[1].split(" of ")[0])
    assert len(run.t) == cycles


def test_check_reports_every_problem_and_passes_good_files(tmp_path):
    good = [str(REPO / "configs" / "arms" / "armctl-4.yaml"), *map(str, DEMOS)]
    result = armctl_here("check", *good)
    assert result.returncode == 0, result.stderr
    assert result.stdout.count(": ok") == len(good)
    bad = tmp_path / "bad.yaml"
    bad.write_text("arm: armctl-4\nunits: degs\nwaypoints:\n  - shoulder: {quat: [1, 0]}\n"
                   "  - elbow: {angle: 500}\n")
    bad_arm = tmp_path / "arm.yaml"
    bad_arm.write_text((REPO / "configs" / "arms" / "armctl-4.yaml").read_text().replace(
        "axis: [0, 0, 1]", "axis: [0, 0, 0]"))
    result = armctl_here("check", str(bad), str(bad_arm), *good[:1])
    assert result.returncode == 2
    lines = result.stderr.replace(str(tmp_path) + "/", "").splitlines()
    assert lines[0] == "bad.yaml:2: units: expected one of deg, rad, got 'degs'"
    assert lines[1] == "bad.yaml:4: waypoints[0].shoulder.quat: expected 4 numbers, got 2"
    assert any(line.startswith("arm.yaml:") and "joints[0].axis" in line for line in lines)
    assert "armctl-4.yaml: ok" in result.stdout


def test_check_refuses_a_baud_rate_the_servos_and_the_sdk_do_not_share(tmp_path):
    text = (REPO / "configs" / "arms" / "armctl-4.yaml").read_text()
    line = next(i for i, row in enumerate(text.splitlines(), 1) if "baudrate: 1000000" in row)
    arm = tmp_path / "fast.yaml"
    arm.write_text(text.replace("baudrate: 1000000", "baudrate: 4500000"))  # the e-manual's top rate
    result = armctl_here("check", str(arm))
    assert result.returncode == 2
    assert result.stderr.splitlines() == [f"{arm}:{line}: bus.baudrate: expected one of 9600, 57600, 115200, "
                                          "1000000, 2000000, 3000000, 4000000, got 4500000"]


def test_plan_prints_the_table_and_writes_csv_and_plot(tmp_path):
    csv, png = tmp_path / "p.csv", tmp_path / "p.png"
    result = armctl_here("plan", "wave", "--csv", str(csv), "--plot", str(png))
    assert result.returncode == 0, result.stderr
    for text in ("over the top to up-right", "shoulder_yaw", "peak [deg/s]", "duration:"):
        assert text in result.stdout
    table = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert table.shape[1] == 5 and table[-1, 0] == pytest.approx(float(
        result.stdout.split("duration: ")[1].split(" s")[0]), abs=1e-3)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_plan_of_a_missing_file_is_bad_input(tmp_path):
    result = armctl_here("plan", str(tmp_path / "nope.yaml"))
    assert result.returncode == 2
    assert result.stderr.strip() == f"{tmp_path / 'nope.yaml'}: cannot read the file: No such file or directory"


def _installed() -> bool:
    """True when `python -m armctl` from elsewhere finds an installed armctl with its data."""
    probe = [sys.executable, "-c", "import armctl.configs"]
    return subprocess.run(probe, capture_output=True, cwd="/").returncode == 0


@pytest.mark.skipif(not _installed(), reason="armctl is not installed (pip install .): nothing to find")
def test_the_installed_package_finds_demos_and_presets_from_any_directory(tmp_path):
    result = armctl("plan", "openmanipulator-x", "--arm", "openmanipulator-x", cwd=tmp_path)
    assert result.returncode == 0, result.stderr


def test_a_demo_runs_on_another_arm_with_arm_override(tmp_path):
    # armctl-6 is armctl-4 with a wrist: the wave plans and runs on it unchanged. (Its shoulder links
    # once collided with each other in the generated model, and the run ended in a tracking fault.)
    result = armctl_here("run", "wave", "--arm", "armctl-6")
    assert result.returncode == 0, result.stderr
    assert "wave.yaml on armctl-6 (simulation):" in result.stdout


@pytest.mark.parametrize("options, message", [
    (["--rate", "100000"], "--rate 100000: the simulation runs at most 1000 Hz"),
    (["--rate", "0"], "--rate 0: expected a positive number of Hz"),
    (["--tracking-time", "-1"], "--tracking-time -1: expected a number of seconds, 0 or more"),
    (["--tracking-error", "-3"], "--tracking-error -3: expected a number of degrees, 0 or more"),
    (["--sim-block-joint", "shoulder_pitch=5:-5"], "--sim-block-joint shoulder_pitch=5:-5: LO must be below HI, "
                                                   "got 5° and -5°"),
    (["--log", "/nonexistent/x.csv"], "--log /nonexistent/x.csv: the folder /nonexistent does not exist"),
    (["--snapshot", "/nonexistent/x.png"], "--snapshot /nonexistent/x.png: the folder /nonexistent does not exist"),
    (["--viewer"], "--viewer needs a display"),
])
def test_run_options_are_refused_before_anything_with_their_name_and_units(options, message, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    result = armctl_here("run", "wave", *options, cwd=REPO)
    assert result.returncode == 2, result.stderr
    assert message in result.stderr
    assert result.stdout == ""  # refused before planning, let alone running
    assert "Traceback" not in result.stderr and "motion stopped" not in result.stderr


def test_plan_refuses_an_unwritable_csv_before_printing_the_plan():
    result = armctl_here("plan", "wave", "--csv", "/nonexistent/x.csv")
    assert result.returncode == 2
    assert "--csv /nonexistent/x.csv: the folder /nonexistent does not exist" in result.stderr
    assert result.stdout == ""


def test_check_says_warnings_as_warnings_and_hints_at_the_other_unit(tmp_path):
    job = tmp_path / "job.yaml"
    job.write_text("arm: armctl-4\nunits: rad\nwaypoints:\n  - time: 0\n    shoulder: {quat: [2, 0, 0, 0]}\n"
                   "    elbow: {angle: 0}\n  - duration: 2\n    shoulder: {euler: [0, 0, 90], seq: ZYX}\n")
    arm = tmp_path / "arm.yaml"
    arm.write_text((REPO / "configs" / "arms" / "armctl-4.yaml").read_text().replace(
        "limits: [-150, 150] ", "limits: [-2.6, 2.6] ", 1))
    result = armctl_here("check", str(job), str(arm))
    assert result.returncode == 0, result.stderr
    said = result.stderr.replace(str(tmp_path) + "/", "").splitlines()
    assert "armctl: warning: job.yaml:5: waypoints[0].shoulder.quat: quaternion has norm 2; normalised" in said
    assert ("armctl: warning: job.yaml:8: waypoints[1].shoulder.euler: 90 rad is more than a full turn; "
            "did you mean units: deg?") in said
    assert any(line.startswith("armctl: warning: arm.yaml:") and "limits of at most 2.6 deg: did you mean "
               "units: rad?" in line for line in said), said


def test_a_rate_the_bus_cannot_carry_is_refused_before_the_port_is_opened(tmp_path):
    # XM430 x 4: Sync Write 10 + 4 + 4 x (1 + 4), Fast Sync Read 10 + 4 + 4, its reply 8 + 4 x (4 + 10):
    # 116 bytes of 10 bits a cycle; 57600 baud carries 49.7 cycles a second
    result = armctl_here("run", "wave", "--port", str(tmp_path / "no-such-port"), "--baud", "57600")
    assert result.returncode == 2, result.stderr
    assert "--rate 100: at 57600 baud a cycle's 116 bytes leave room for at most 49 Hz" in result.stderr
    assert "no such device" not in result.stderr  # refused before the port was tried


def test_an_opengl_setting_mujoco_refuses_is_a_setup_problem_said_before_anything():
    env = {**os.environ, "MUJOCO_GL": "bogus"}
    result = subprocess.run([sys.executable, "-m", "armctl", "run", "wave", "--snapshot", "x.png"],
                            capture_output=True, text=True, cwd=REPO, env=env, timeout=120, stdin=subprocess.DEVNULL)
    assert result.returncode == 2, result.stderr
    assert "armctl: MUJOCO_GL=bogus: invalid value for environment variable MUJOCO_GL" in result.stderr
    assert result.stdout == "" and "Traceback" not in result.stderr
