"""Teaching a real arm over `armctl emulate` / VirtualBus: `armctl calibrate` and `armctl setup`."""

from __future__ import annotations

import dataclasses
import math
import re
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from armctl.cli.calibrate import calibrate, calibrated_text
from armctl.config import find_arm, load_arm
from armctl.emulator import VirtualBus
from armctl.hardware.dynamixel.backend import DynamixelBackend
from conftest import armctl_here
from test_cli_bus import emulated, present_angles

REPO = Path(__file__).resolve().parents[2]
TICK = 2 * math.pi / 4096  # [rad] one position tick of an X-series servo

pytestmark = pytest.mark.usefixtures("patient_sdk")


def armctl(*args: str, stdin: str = "") -> subprocess.CompletedProcess:
    """`armctl ARGS` in this process (`conftest.armctl_here`), with `stdin` what the user types."""
    return armctl_here(*args, cwd=REPO, stdin=stdin)


def go_to(tmp_path: Path, device: str, **angles: float) -> None:
    """`armctl run` a one-waypoint `joints:` file on the bus: the arm ends there, torque off."""
    pose = tmp_path / "pose.yaml"
    pins = ", ".join(f"{name}: {value:g}" for name, value in angles.items())
    pose.write_text(f"arm: armctl-4\nwaypoints:\n  - joints: {{{pins}}}\n    duration: 0.5\n")
    run = armctl("run", str(pose), "--port", device)
    assert run.returncode == 0, run.stderr


@pytest.fixture(scope="module")
def ideal_bus():
    """`armctl emulate --arm armctl-4 --ideal`: ideal servos stay where they are with torque off."""
    emulator, device = emulated("--ideal")
    yield device
    emulator.send_signal(signal.SIGTERM)
    emulator.wait(timeout=30)
    assert emulator.returncode == 0


@pytest.fixture
def lone_servo():
    """`armctl emulate --arm armctl-4 --lone-servo elbow_pitch`: one XM430-W350 as shipped, id 1 at 57600."""
    emulator, device = emulated("--ideal", "--lone-servo", "elbow_pitch")
    yield device
    emulator.send_signal(signal.SIGTERM)
    emulator.wait(timeout=30)
    assert emulator.returncode == 0


def test_calibrate_makes_the_pose_read_zero_and_keeps_every_other_byte(tmp_path, ideal_bus):
    preset, device = find_arm("armctl-4"), ideal_bus
    out = tmp_path / "calibrated.yaml"
    go_to(tmp_path, device, shoulder_yaw=20, shoulder_pitch=-15, shoulder_roll=10, elbow_pitch=30)
    # the joints: file ended on its pin, read off the bus with the preset's offsets
    np.testing.assert_allclose(present_angles(device, load_arm(preset)), np.radians([20, -15, 10, 30]),
                               atol=math.radians(0.5))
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


def test_setup_gives_the_lone_servo_its_id_and_baud_and_scan_finds_it_there(lone_servo):
    # every rate the XM430 has is searched by the README's same command (tests/test_readme.py)
    result = armctl("setup", "--arm", "armctl-4", "--port", lone_servo, "--joint", "elbow_pitch", "--baud", "57600",
                    "1000000", "4000000")
    assert result.returncode == 0, result.stderr
    assert result.stdout == ("elbow_pitch (XM430-W350): id 1 -> 4, baud 57600 -> 1000000; answers a ping at id 4, "
                             "1000000 bit/s\n")
    scan = armctl("scan", "--port", lone_servo, "--baud", "57600", "1000000")  # gone from the factory rate
    assert scan.returncode == 0, scan.stderr
    assert scan.stdout.splitlines()[1:] == [" 1000000    4  XM430-W350          45"]


def test_setup_is_not_fooled_by_the_late_status_of_its_id_write():
    """Each status packet 10 ms late (the emulator's --latency): the status of the ID write, which
    setup does not take as an answer, came after the line had been quiet for 3 ms, and the ping
    after took it for its own reply (the SDK matches replies by id alone), reading its CRC as the
    model number ("answers as 3385"). The write now waits for its status before the quiet."""
    emulator, device = emulated("--ideal", "--lone-servo", "elbow_pitch", "--latency", "10")
    try:
        result = armctl("setup", "--arm", "armctl-4", "--port", device, "--joint", "elbow_pitch", "--baud", "57600")
    finally:
        emulator.send_signal(signal.SIGTERM)
        emulator.wait(timeout=30)
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("elbow_pitch (XM430-W350): id 1 -> 4, baud 57600 -> 1000000; answers a ping at id 4")


def test_setup_walks_through_the_joints_asking_to_connect_each(lone_servo):
    """One servo stands in for each joint's in turn (armctl-4's are all XM430-W350s): renamed four times."""
    result = armctl("setup", "--arm", "armctl-4", "--port", lone_servo, "--baud", "57600", "1000000",
                    stdin="\n" * 4)
    assert result.returncode == 0, result.stderr
    assert result.stdout.count("Connect only ") == 4
    assert result.stdout.startswith("Connect only shoulder_yaw's servo (XM430-W350; it becomes id 1 at 1000000 bit/s)")
    changes = [line.split(": ", 1)[-1] for line in result.stdout.splitlines()]
    assert changes == ["shoulder_yaw (XM430-W350): id 1, baud 57600 -> 1000000; answers a ping at id 1, 1000000 bit/s",
                       "shoulder_pitch (XM430-W350): id 1 -> 2, baud 1000000; answers a ping at id 2, 1000000 bit/s",
                       "shoulder_roll (XM430-W350): id 2 -> 3, baud 1000000; answers a ping at id 3, 1000000 bit/s",
                       "elbow_pitch (XM430-W350): id 3 -> 4, baud 1000000; answers a ping at id 4, 1000000 bit/s"]
    refused = armctl("setup", "--arm", "armctl-6", "--port", lone_servo, "--joint", "wrist_pitch", "--baud", "1000000")
    assert refused.returncode == 2
    assert refused.stderr == ("armctl setup: the servo on the bus (id 4 at 1000000) is a XM430-W350; the arm file "
                              "gives wrist_pitch a XM430-W210: connect that one, or fix the arm file; nothing was "
                              "changed\n")


def test_setup_refuses_when_more_than_one_servo_answers(ideal_bus):
    result = armctl("setup", "--arm", "armctl-4", "--port", ideal_bus, "--joint", "elbow_pitch", "--baud", "1000000")
    assert result.returncode == 2
    assert result.stderr == ("armctl setup: 4 servos answer (id 1 at 1000000, id 2 at 1000000, id 3 at 1000000, "
                             "id 4 at 1000000); connect elbow_pitch's servo alone and try again; nothing was changed\n")


def test_offsets_are_written_in_the_files_units_and_the_arm_file_itself_is_not_overwritten(tmp_path):
    from armctl.cli.calibrate import JointCalibration

    preset = find_arm("armctl-4").read_text()
    in_radians = tmp_path / "rad.yaml"
    in_radians.write_text(preset.replace("units: deg", "units: rad").replace("[-150, 150]", "[-2.6, 2.6]")
                          .replace("[-110, 110]", "[-1.9, 1.9]").replace("[-145, 145]", "[-2.5, 2.5]")
                          .replace("max_velocity: 180", "max_velocity: 3.1").replace("max_acceleration: 720",
                                                                                     "max_acceleration: 12")
                          .replace("shoulder_pitch: -85", "shoulder_pitch: -1.48").replace("elbow_pitch: 140",
                                                                                           "elbow_pitch: 2.44"))
    spec = load_arm(in_radians)
    calibrations = [JointCalibration(j.name, 0.0, 0.0, 1, 1) for j in spec.joints]
    calibrations[1] = calibrations[1]._replace(offset=-0.1234567, direction=-1)
    text = calibrated_text(in_radians, calibrations)
    assert "servo: {id: 2, model: XM430-W350, offset: -0.123457, direction: -1}" in text
    assert "servo: {id: 1, model: XM430-W350, offset: 0, direction: 1}" in text
    refused = armctl("calibrate", "--arm", str(in_radians), "--port", "/dev/null", "--out", str(in_radians))
    assert refused.returncode == 2
    assert refused.stderr == (f"--out {in_radians}: is the arm file itself; write a new file, review it, "
                              "then use it\n")
