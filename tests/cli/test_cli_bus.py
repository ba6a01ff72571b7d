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


def present_angles(device: str, arm) -> np.ndarray:
    """Each servo's Present_Position read straight off the bus [rad], with the arm's offsets."""
    port, handler = PortHandler(device), Protocol2PacketHandler()
    assert port.openPort()
    try:
        angles = []
        for joint in arm.joints:
            ticks, result, error = handler.read4ByteTxRx(port, joint.servo.id, PRESENT_POSITION)
            assert (result, error) == (COMM_SUCCESS, 0)
            ticks = ticks - (1 << 32) if ticks >= 1 << 31 else ticks
            angles.append(ticks_to_radians(ticks, offset=joint.servo.offset, direction=joint.servo.direction))
        return np.array(angles)
    finally:
        port.closePort()


def test_a_demo_over_the_virtual_bus_ends_at_its_last_waypoint_with_one_write_and_one_read_a_cycle(tmp_path):
    arm = load_arm(find_arm("armctl-4"))
    stats, log = tmp_path / "stats.json", tmp_path / "run.csv"
    emulator = subprocess.Popen([sys.executable, "-m", "armctl", "emulate", "--arm", "armctl-4", "--stats", str(stats)],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO,
                                stdin=subprocess.DEVNULL)
    try:
        device = emulator.stdout.readline().strip()
        assert device.startswith("/dev/"), emulator.stderr.read()
        run = subprocess.run([sys.executable, "-m", "armctl", "run", "wave", "--port", device, "--hold",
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
    retries = int(re.search(r"retries=(\d+)", run.stdout).group(1))
    assert len(read_run_log(log).t) == cycles
    counted = json.loads(stats.read_text())
    assert counted["SYNC_WRITE"] == cycles  # one Goal_Position write a cycle, nothing else
    # one Fast Sync Read a cycle, the retried ones again, and the reads at start (the present
    # position before planning from it, enable's hold, the controller's first read); no status polls
    extra = counted["FAST_SYNC_READ"] - cycles - retries
    assert 0 <= extra <= 4, counted
    assert "SYNC_READ" not in counted  # the firmware has Fast Sync Read: no fallback
