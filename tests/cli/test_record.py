"""`armctl record` against the virtual bus: poses taught by hand become a waypoint file that
`armctl check` accepts and `armctl run` replays to the last pose within 0.5°.

The "hand" is the servo itself, driven through the same bus between two captures (torque on,
a goal, torque off again), as a person would turn the limp joint; the ideal servos of the
virtual bus then stay where they were left, as a limp joint with friction does.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest

from armctl.cli.record import capture_on_clock, capture_on_enter, waypoint_text
from armctl.config import find_arm, load_arm, load_waypoints
from armctl.dynamixel.units import radians_to_ticks
from armctl.emulator import VirtualBus
from armctl.hardware.dynamixel.servos import ArmServos
from conftest import armctl_here

pytestmark = pytest.mark.usefixtures("patient_sdk")

ARM = load_arm(find_arm("armctl-4"))
TAUGHT = [  # [deg] shoulder_yaw, shoulder_pitch, shoulder_roll, elbow_pitch: clear of the table and itself
    {"shoulder_yaw": 30.0, "shoulder_pitch": -20.0, "elbow_pitch": -40.0},
    {"shoulder_yaw": -25.0, "shoulder_roll": 15.0, "elbow_pitch": -70.0},
    {"shoulder_pitch": -45.0, "elbow_pitch": -20.0},
]


@pytest.fixture(scope="module")
def bus():
    with VirtualBus(ARM) as served:
        yield served


def turn_by_hand(servos: ArmServos, angles: dict[str, float]) -> None:
    """Move the named joints to `angles` [deg] as a hand would, and let go (torque off again)."""
    for info in servos.select(list(angles)):
        joint = ARM.joints[ARM.joint_names.index(info.joint)]
        goal = radians_to_ticks(math.radians(angles[info.joint]), offset=joint.servo.offset,
                                direction=joint.servo.direction)
        servos.torque([info], True)
        servos.bus.write(info.id, info.model.register("Goal_Position"), goal)
    for _ in range(500):  # a bound on polls, not a timing assertion
        now = servos.read()
        if all(abs(math.degrees(now[name].position) - a) < 0.2 for name, a in angles.items()):
            break
        time.sleep(0.01)
    servos.torque(servos.select(list(angles)), False)


def test_poses_taught_by_hand_are_written_checked_and_replayed(bus, tmp_path):
    out = tmp_path / "taught.yaml"
    with ArmServos(ARM, bus.port) as servos:
        servos.torque(servos.servos, False)
        moves = iter(TAUGHT)

        def ask(prompt: str) -> str:  # the user: turns the arm, then presses Enter; q when done
            move = next(moves, None)
            if move is None:
                return "q"
            turn_by_hand(servos, move)
            return ""

        def read():
            return {joint: r.position for joint, r in servos.read().items()}

        poses = capture_on_enter(read, ask, say=lambda line: None)
    assert len(poses) == 3
    expected = {name: 0.0 for name in ARM.joint_names}
    for pose, move in zip(poses, TAUGHT):
        expected.update(move)
        np.testing.assert_allclose([math.degrees(pose[n]) for n in ARM.joint_names],
                                   [expected[n] for n in ARM.joint_names], atol=0.2)
    out.write_text(waypoint_text("armctl-4", poses, None, "taught in a test"))
    job = load_waypoints(out)
    assert [w.joints.angles for w in job.waypoints] == [pytest.approx(p, abs=1e-6) for p in poses]
    assert armctl_here("check", str(out)).returncode == 0
    with ArmServos(ARM, bus.port) as servos:  # somewhere else first: the replay has to get there
        turn_by_hand(servos, {"shoulder_yaw": 60.0, "elbow_pitch": -10.0})
    replay = armctl_here("run", str(out), "--port", bus.port)
    assert replay.returncode == 0, replay.stderr
    with ArmServos(ARM, bus.port) as servos:
        ended = servos.read()
    np.testing.assert_allclose([ended[n].position for n in ARM.joint_names],
                               [poses[-1][n] for n in ARM.joint_names], atol=math.radians(0.5))


def test_record_on_a_clock_writes_durations_and_leaves_the_free_joints_limp(bus, tmp_path):
    out = tmp_path / "clocked.yaml"
    result = armctl_here("record", str(out), "--arm", "armctl-4", "--port", bus.port, "--joints",
                         "shoulder_yaw,elbow_pitch", "--every", "0.1", "--for", "0.2")
    assert result.returncode == 0, result.stderr
    assert result.stdout.splitlines()[0] == "torque off on shoulder_yaw, elbow_pitch; holding shoulder_pitch, shoulder_roll"
    assert f"wrote {out} (3 poses)" in result.stdout
    assert result.stdout.splitlines()[-1] == "torque stays off on shoulder_yaw, elbow_pitch: the arm is limp there (the others hold)"
    job = load_waypoints(out)
    assert [w.duration for w in job.waypoints] == [None, 0.1, 0.1]
    assert job.arm == "armctl-4"  # a preset by its name
    with ArmServos(ARM, bus.port) as servos:
        assert servos.torque_enabled() == {"shoulder_yaw": False, "shoulder_pitch": True, "shoulder_roll": True,
                                           "elbow_pitch": False}
        servos.torque(servos.servos, False)


def test_a_clocked_capture_takes_one_more_pose_than_intervals():
    reads = iter(range(100))
    poses = capture_on_clock(lambda: {"j": float(next(reads))}, 0.01, 0.03, say=lambda line: None)
    assert poses == [{"j": 0.0}, {"j": 1.0}, {"j": 2.0}, {"j": 3.0}]


@pytest.mark.parametrize("options, message", [
    (["--every", "0.5"], "--every and --for go together"),
    (["--every", "0", "--for", "1"], "--every 0: expected a positive number of seconds"),
    (["--every", "0.001", "--for", "100"], "--every 0.001 --for 100: more than 10000 poses"),
    (["--joints", "wrist"], "unknown joint(s) wrist; the arm armctl-4 has: shoulder_yaw"),
])
def test_bad_options_exit_2_before_torque_changes(bus, tmp_path, options, message):
    result = armctl_here("record", str(tmp_path / "x.yaml"), "--arm", "armctl-4", "--port", bus.port, *options)
    assert result.returncode == 2, result.stderr
    assert message in result.stderr
    assert not (tmp_path / "x.yaml").exists()


def test_nothing_captured_writes_nothing(bus, tmp_path):
    result = armctl_here("record", str(tmp_path / "x.yaml"), "--arm", "armctl-4", "--port", bus.port, stdin="q\n")
    assert result.returncode == 2
    assert "no pose captured; nothing was written" in result.stderr
    assert not (tmp_path / "x.yaml").exists()


def test_the_recording_names_its_arm_file_from_its_own_folder(tmp_path):
    from armctl.cli.record import arm_reference

    (tmp_path / "arms").mkdir()
    (tmp_path / "rec").mkdir()
    arm = tmp_path / "arms" / "my-arm.yaml"
    arm.write_text((Path(find_arm("armctl-4"))).read_text())
    assert arm_reference(str(arm), tmp_path / "rec" / "taught.yaml") == "../arms/my-arm.yaml"
    assert arm_reference("armctl-4", tmp_path / "rec" / "taught.yaml") == "armctl-4"
