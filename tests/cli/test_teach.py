"""Teaching a real arm over `armctl emulate` / VirtualBus: `armctl calibrate` and `armctl setup`."""

from __future__ import annotations

import dataclasses
import math
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from armctl.cli.calibrate import calibrate, calibrated_text
from armctl.config import find_arm, load_arm
from armctl.emulator import VirtualBus
from armctl.hardware.dynamixel.backend import DynamixelBackend
from test_cli_bus import emulated, present_angles

REPO = Path(__file__).resolve().parents[2]
TICK = 2 * math.pi / 4096  # [rad] one position tick of an X-series servo

pytestmark = pytest.mark.usefixtures("patient_sdk")


def armctl(*args: str, stdin: str | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "armctl", *args], capture_output=True, text=True, cwd=REPO,
                          timeout=120, input=stdin, stdin=None if stdin is not None else subprocess.DEVNULL)


def go_to(tmp_path: Path, device: str, **angles: float) -> None:
    """`armctl run` a one-waypoint `joints:` file on the bus: the arm ends there, torque off."""
    pose = tmp_path / "pose.yaml"
    pins = ", ".join(f"{name}: {value:g}" for name, value in angles.items())
    pose.write_text(f"arm: armctl-4\nwaypoints:\n  - joints: {{{pins}}}\n    duration: 0.5\n")
    run = armctl("run", str(pose), "--port", device)
    assert run.returncode == 0, run.stderr


def test_calibrate_makes_the_pose_read_zero_and_keeps_every_other_byte(tmp_path):
    preset = find_arm("armctl-4")
    out = tmp_path / "calibrated.yaml"
    emulator, device = emulated("--ideal")  # ideal servos stay where they are with torque off
    try:
        go_to(tmp_path, device, shoulder_yaw=20, shoulder_pitch=-15, shoulder_roll=10, elbow_pitch=30)
        result = armctl("calibrate", "--arm", "armctl-4", "--port", device, "--out", str(out), "--yes")
        assert result.returncode == 0, result.stderr
        assert re.search(r"shoulder_yaw\s+0\.000\s+20\.\d{3}  \+1", result.stdout), result.stdout
        assert "torque is off" in result.stdout
        calibrated = load_arm(out)
        # with the new file the pose reads 0 within a tick
        np.testing.assert_allclose(present_angles(device, calibrated), 0.0, atol=TICK)
        # every byte but the offsets' numbers as it was, comments included
        offsets = re.compile(r"offset: [-0-9.]+")
        assert offsets.sub("offset: X", out.read_text()) == offsets.sub("offset: X", preset.read_text())
        assert out.read_text() != preset.read_text()

        # a pose 40° round the yaw would put its ±150° limit at 190° from the servo's centre: refused
        go_to(tmp_path, device, shoulder_yaw=40, shoulder_pitch=0, shoulder_roll=0, elbow_pitch=0)
        refused = tmp_path / "refused.yaml"
        result = armctl("calibrate", "--arm", "armctl-4", "--port", device, "--out", str(refused), "--yes")
        assert result.returncode == 2 and not refused.exists()
        assert result.stderr.startswith("armctl: joint shoulder_yaw: in this pose its servo reads 40.0° from "
                                        "centre, and with that offset expected limits the servo can reach"), \
            result.stderr
    finally:
        emulator.send_signal(signal.SIGTERM)
        emulator.wait(timeout=30)


def test_calibrate_sets_each_direction_from_the_sense_of_a_move(tmp_path):
    """A servo mounted mirrored (the bus's elbow turns the other way than the file says) gets
    direction -1; the others keep +1. The "hand" moving each joint is the servo itself, driven
    through the same bus between the prompts."""
    written = load_arm(find_arm("armctl-4"))
    mirrored = dataclasses.replace(written.joints[3], servo=dataclasses.replace(written.joints[3].servo, direction=-1))
    truth = dataclasses.replace(written, joints=written.joints[:3] + (mirrored,))
    asked = []
    with VirtualBus(truth) as bus, DynamixelBackend(written, bus.port) as backend:
        def hand(prompt: str) -> str:
            asked.append(prompt)
            name = re.match(r"Move (\w+) ", prompt)
            if name:  # turn the joint 10° in its true positive sense, then let go
                i = written.joint_names.index(name[1])
                sense = truth.joints[i].servo.direction * written.joints[i].servo.direction
                target = np.asarray(backend.read().position, dtype=float)
                target[i] += sense * math.radians(10)
                backend.enable([name[1]])
                backend.command(target)
                for _ in range(500):  # a bound on polls, not a timing assertion
                    if abs(backend.read().position[i] - target[i]) < math.radians(0.5):
                        break
                    time.sleep(0.01)
                backend.disable([name[1]])
            return ""

        calibrations = calibrate(backend, written, hand, say=lambda line: None)
    assert [c.direction for c in calibrations] == [1, 1, 1, -1]
    assert asked[0].startswith("Put armctl-4 in its zero pose: every joint at 0")
    assert asked[1].startswith("Move shoulder_yaw a little (10° or so) in its positive sense, counter-clockwise "
                               "seen from the tip of its axis [0, 0, 1]")
    text = calibrated_text(find_arm("armctl-4"), calibrations)
    assert "servo: {id: 4, model: XM430-W350, offset: 0, direction: -1}" in text
