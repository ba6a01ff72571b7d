"""`armctl run --port` over `armctl emulate`, both as subprocesses: the whole hardware path.

The emulator's servos are the MuJoCo model of the arm; the real dynamixel-sdk talks to them
through the pty. The emulator counts every instruction it receives, so the test can check the
driver's cycle: exactly one Sync Write and one Fast Sync Read per control cycle, plus the
low-rate status polls and the retries the run summary reports.
"""

from __future__ import annotations

import json
import math
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from dynamixel_sdk import COMM_SUCCESS, PortHandler, Protocol2PacketHandler

from armctl.config import find_arm, load_arm
from armctl.dynamixel.units import ticks_to_radians
from armctl.control.runlog import read_run_log

REPO = Path(__file__).resolve().parents[2]
PRESENT_POSITION = 132

pytestmark = pytest.mark.usefixtures("patient_sdk")


def read_each(device: str, arm, read) -> list:
    """read(port, handler, joint) for every joint, straight off the bus."""
    port, handler = PortHandler(device), Protocol2PacketHandler()
    assert port.openPort()
    try:
        return [read(port, handler, joint) for joint in arm.joints]
    finally:
        port.closePort()


def present_angles(device: str, arm) -> np.ndarray:
    """Each servo's Present_Position read straight off the bus [rad], with the arm's offsets."""

    def angle(port, handler, joint):
        ticks, result, error = handler.read4ByteTxRx(port, joint.servo.id, PRESENT_POSITION)
        assert (result, error) == (COMM_SUCCESS, 0)
        ticks = ticks - (1 << 32) if ticks >= 1 << 31 else ticks
        return ticks_to_radians(ticks, offset=joint.servo.offset, direction=joint.servo.direction)

    return np.array(read_each(device, arm, angle))


SHORT = """\
arm: armctl-4
units: deg
waypoints:
  - shoulder: {euler: [20, -20, 0], seq: ZYX}
    elbow: {angle: -30}
  - duration: 1
    shoulder: {quat: [1, 0, 0, 0]}
    elbow: {angle: 0}
"""  # a second of motion after the lead-in; the README runs the 11 s wave demo over the bus


def test_a_motion_over_the_virtual_bus_ends_at_its_last_waypoint_with_one_write_and_one_read_a_cycle(tmp_path):
    arm = load_arm(find_arm("armctl-4"))
    stats, log, job = tmp_path / "stats.json", tmp_path / "run.csv", tmp_path / "short.yaml"
    job.write_text(SHORT)
    emulator, device = emulated("--stats", str(stats))
    try:
        run = subprocess.run([sys.executable, "-m", "armctl", "run", str(job), "--port", device, "--hold",
                              "--log", str(log)], capture_output=True, text=True, cwd=REPO, timeout=120,
                             stdin=subprocess.DEVNULL)
        assert run.returncode == 0, run.stderr
        # held at the last waypoint (home: every joint at 0), against gravity, read off the bus
        np.testing.assert_allclose(present_angles(device, arm), 0.0, atol=math.radians(1.0))
    finally:
        emulator.send_signal(signal.SIGTERM)
        emulator.wait(timeout=30)
    assert emulator.returncode == 0
    cycles = int(run.stdout.split("completed: ")[1].split(" of ")[0])
    retries = int(re.search(r"(\d+) retr(?:y|ies)", run.stdout).group(1))
    assert len(read_run_log(log).t) == cycles
    counted = json.loads(stats.read_text())
    assert counted["SYNC_WRITE"] == cycles  # one Goal_Position write a cycle, nothing else
    # one Fast Sync Read a cycle, the retried ones again, and the reads at start (the present
    # position before planning from it, enable's hold, the controller's first read); no status polls
    extra = counted["FAST_SYNC_READ"] - cycles - retries
    assert 0 <= extra <= 4, counted
    assert "SYNC_READ" not in counted  # the firmware has Fast Sync Read: no fallback


TORQUE_ENABLE = 64


def torque_states(device: str, arm) -> list[int]:
    """Each servo's Torque Enable read straight off the bus."""

    def torque(port, handler, joint):
        value, result, _ = handler.read1ByteTxRx(port, joint.servo.id, TORQUE_ENABLE)
        assert result == COMM_SUCCESS
        return value

    return read_each(device, arm, torque)


def emulated(*options: str) -> tuple[subprocess.Popen, str]:
    emulator = subprocess.Popen([sys.executable, "-m", "armctl", "emulate", "--arm", "armctl-4", *options],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO,
                                stdin=subprocess.DEVNULL)
    device = emulator.stdout.readline().strip()
    assert device.startswith("/dev/"), emulator.stderr.read()
    return emulator, device


def run_until_logged(device: str, log: Path, rows: int, *options: str) -> subprocess.Popen:
    """`armctl run wave --port DEVICE --log LOG`, returned once LOG has `rows` rows (the arm moving)."""
    process = subprocess.Popen([sys.executable, "-m", "armctl", "run", "wave", "--port", device, "--log", str(log),
                                *options], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO,
                               stdin=subprocess.DEVNULL)
    for _ in range(1200):  # a bound on polls, not a timing assertion
        if log.exists() and log.read_text().count("\n") > rows or process.poll() is not None:
            break
        time.sleep(0.05)
    return process


@pytest.mark.parametrize("number, said", [(signal.SIGTERM, "SIGTERM"), (signal.SIGHUP, "SIGHUP (terminal closed)")])
def test_sigterm_and_sighup_stop_safely_with_torque_off_and_a_complete_log(tmp_path, number, said):
    arm = load_arm(find_arm("armctl-4"))
    log = tmp_path / "run.csv"
    emulator, device = emulated()
    try:
        process = run_until_logged(device, log, 40)
        assert process.poll() is None, process.communicate()
        process.send_signal(number)
        out, err = process.communicate(timeout=60)
        assert process.returncode == 1, err
        assert f"armctl: interrupted ({said}): motion stopped; torque off" in err
        assert "Traceback" not in err
        cycles = int(out.split("interrupted: ")[1].split(" of ")[0])
        assert len(read_run_log(log).t) == cycles  # complete up to the stop
        assert "torque: off" in out
        assert torque_states(device, arm) == [0] * len(arm.joints)  # the arm file says torque_off_on_exit: true
    finally:
        emulator.send_signal(signal.SIGTERM)
        emulator.wait(timeout=30)


def test_a_busy_port_is_refused_before_anything_and_names_the_holder(tmp_path):
    emulator, device = emulated()
    holder = subprocess.Popen([sys.executable, "-c", f"import serial, sys; s = serial.Serial({device!r}, exclusive=True); "
                               "print('open', flush=True); sys.stdin.read()"], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "open"
        run = subprocess.run([sys.executable, "-m", "armctl", "run", "wave", "--port", device],
                             capture_output=True, text=True, cwd=REPO, timeout=120, stdin=subprocess.DEVNULL)
        assert run.returncode == 2, run.stderr
        assert f"cannot open {device}: the port is in use by another program (pid {holder.pid} (python" in run.stderr
        assert "nothing was moved" in run.stderr
        assert "motion stopped" not in run.stderr and "torque" not in run.stderr
    finally:
        holder.kill()
        emulator.send_signal(signal.SIGTERM)
        emulator.wait(timeout=30)


def test_the_bus_lost_mid_run_is_a_fault_that_claims_no_torque_off(tmp_path):
    log = tmp_path / "run.csv"
    emulator, device = emulated()
    try:
        process = run_until_logged(device, log, 40)
        emulator.kill()  # the cable pulled, as far as armctl can tell
        emulator.wait(timeout=30)
        out, err = process.communicate(timeout=120)
    finally:
        emulator.kill()
    assert process.returncode == 1, err
    assert "Traceback" not in err
    assert "torque off\n" not in err and "torque: off" not in out
    assert "motion stopped; torque not confirmed off" in err
    assert "cut the servo power" in err
    assert "the serial port failed" in err
    cycles = int(out.split("fault: ")[1].split(" of ")[0])
    assert len(read_run_log(log).t) == cycles
