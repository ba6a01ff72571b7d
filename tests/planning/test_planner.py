"""The planner: waypoints reached exactly, paths on each group's own manifold, limits honoured,
and every refusal with its exact message."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Slerp

from armctl import rotation
from armctl.config.waypoints import load_waypoints
from armctl.errors import PlanningError
from armctl.kinematics.arm import Arm
from armctl.planning.planner import plan
from armctl.trajectory.timing import scale
from conftest import from_scipy, same_rotation_error, to_scipy

REPO = Path(__file__).resolve().parents[2]
DEMOS = sorted((REPO / "configs" / "waypoints").glob("*.yaml"))
ARMS = {name: Arm.from_config(name) for name in ("armctl-4", "armctl-6", "openmanipulator-x")}


def planned(tmp_path: Path, body: str, arm: str = "armctl-4", head: str = ""):
    path = tmp_path / "w.yaml"
    path.write_text(f"arm: {arm}\nunits: deg\n{head}waypoints:\n{body}")
    return plan(load_waypoints(path), ARMS[arm]), path


def refusal(tmp_path: Path, body: str, arm: str = "armctl-4", head: str = "") -> str:
    with pytest.raises(PlanningError) as info:
        planned(tmp_path, body, arm, head)
    return str(info.value).replace(str(tmp_path) + "/", "")


CASES = [(path, interpolation) for path in DEMOS for interpolation in ("slerp", "c1", "c2")
         if (path.stem, interpolation) != ("wave", "c2")]  # refused: see the test after this one


@pytest.mark.parametrize("path, interpolation", CASES, ids=[f"{p.stem}-{i}" for p, i in CASES])
def test_demos_reach_every_waypoint_and_stay_within_the_limits(path, interpolation):
    job = load_waypoints(path)
    arm = ARMS[Path(job.arm).stem]
    result = plan(job, arm, interpolation=interpolation)
    assert result.interpolation == interpolation
    times = np.array([k.time for k in result.keyframes])
    at_keyframes = result.joint_angles(times)
    np.testing.assert_allclose(at_keyframes, np.stack([k.angles for k in result.keyframes]), atol=1e-9)
    # an independent, finer sampling than the planner's own check
    t = np.linspace(0.0, result.duration, int(result.duration * 1000) + 1)
    q = result.joint_angles(t)
    assert np.all(q >= arm.lower - 1e-9) and np.all(q <= arm.upper + 1e-9)
    speed = np.abs(np.diff(q, axis=0)) / np.diff(t)[:, None]
    assert np.all(speed <= arm.max_velocity * 1.01), np.max(speed / arm.max_velocity, axis=0)


def test_a_smooth_curve_that_overshoots_a_limit_is_refused():
    # Near the shoulder's gimbal lock the C2 spline bulges past the yaw limit; the dense check sees it.
    job = load_waypoints(REPO / "configs" / "waypoints" / "wave.yaml")
    with pytest.raises(PlanningError, match=r'segment waypoints\[1\] "up-left" → waypoints\[2\] "over the top '
                                            r'to up-right": joint shoulder_\w+ would reach -?1[15]\d\.\d° at t = .*'
                                            r'outside its limits .* add a waypoint between these two'):
        plan(job, ARMS["armctl-4"], interpolation="c2")


def test_group_targets_are_reached_exactly_in_their_frames(tmp_path):
    body = """\
  - shoulder: {euler: [10, 20, 30], seq: ZYX}
    elbow: {angle: -40}                          # up: the forearm clears the table
  - shoulder: {azimuth: -30, elevation: 15, roll: 5}
    elbow: {axis_angle: {axis: [0, 1, 0], angle: -50}}
  - shoulder: {euler: [90, 0, 0], seq: ZYX}
    elbow: {euler: [90, 30, 0], seq: ZYX, frame: world}
"""
    result, _ = planned(tmp_path, body)
    arm = ARMS["armctl-4"]
    local = arm.group_orientations(np.stack([k.angles for k in result.keyframes]))
    expected = from_scipy(to_scipy([1, 0, 0, 0]).from_euler("ZYX", [10, 20, 30], degrees=True))
    assert same_rotation_error(local["shoulder"][0], expected) < 1e-12
    expected = from_scipy(to_scipy([1, 0, 0, 0]).from_euler("ZXY", [-30, 15, 5], degrees=True))
    assert same_rotation_error(local["shoulder"][1], expected) < 1e-12
    assert result.keyframes[0].angles[3] == pytest.approx(math.radians(-40), abs=1e-12)
    assert result.keyframes[1].angles[3] == pytest.approx(math.radians(-50), abs=1e-12)
    # frame: world — yaw 90° then pitch 30° of the forearm in the world: the elbow's own 30°
    world = arm.group_orientations(result.keyframes[2].angles[None], frame="world")["elbow"][0]
    expected = from_scipy(to_scipy([1, 0, 0, 0]).from_euler("ZYX", [90, 30, 0], degrees=True))
    assert same_rotation_error(world, expected) < 1e-9
    assert result.keyframes[2].angles[3] == pytest.approx(math.radians(30), abs=1e-9)


def test_a_shoulder_slerps_on_s3_with_minimum_jerk_timing(tmp_path):
    body = """\
  - shoulder: {euler: [0, 0, 0], seq: ZYX}
  - duration: 2
    shoulder: {euler: [60, -40, 30], seq: ZYX}
"""
    result, _ = planned(tmp_path, body)
    t = np.linspace(0, 2, 41)
    reached = ARMS["armctl-4"].group_orientations(result.joint_angles(t))["shoulder"]
    ends = np.stack([k.angles for k in result.keyframes])
    ends_q = ARMS["armctl-4"].group_orientations(ends)["shoulder"]
    reference = Slerp([0, 1], to_scipy(ends_q))(scale("minimum-jerk", t / 2).s)  # scipy's slerp
    assert np.max(same_rotation_error(reached, from_scipy(reference))) < 1e-9


def test_a_two_joint_shoulder_moves_its_pointing_on_the_great_arc(tmp_path):
    body = """\
  - shoulder: {euler: [0, 20, 0], seq: ZYX}
  - duration: 2
    shoulder: {euler: [70, 30, 0], seq: ZYX}
"""
    arm = ARMS["openmanipulator-x"]
    result, _ = planned(tmp_path, body, arm="openmanipulator-x")
    group = arm.groups["shoulder"]
    t = np.linspace(0, 2, 41)
    pointing = rotation.rotate(arm.group_orientations(result.joint_angles(t))["shoulder"], group.pointing)
    d0, d1 = (rotation.rotate(arm.group_orientations(k.angles[None])["shoulder"][0], group.pointing)
              for k in result.keyframes)
    s = scale("minimum-jerk", t / 2).s[:, None]
    omega = math.acos(float(np.clip(d0 @ d1, -1, 1)))  # the seed's geometric slerp, written out
    expected = (np.sin((1 - s) * omega) * d0 + np.sin(s * omega) * d1) / math.sin(omega)
    np.testing.assert_allclose(pointing, expected, atol=1e-9)


def test_a_one_joint_group_moves_its_angle_more_than_half_a_turn(tmp_path):
    body = """\
  - shoulder: {euler: [0, -30, 0], seq: ZYX}   # the upper arm raised: the forearm clears the table
    elbow: {angle: -140}
  - duration: 3
    elbow: {angle: 140}
    easing: linear
"""
    result, _ = planned(tmp_path, body)
    t = np.linspace(0, 3, 31)
    elbow = result.joint_angles(t)[:, 3]
    np.testing.assert_allclose(elbow, np.radians(-140 + 280 * t / 3), atol=1e-9)


def test_auto_timed_segments_are_stretched_near_the_gimbal_lock(tmp_path):
    body = """\
  - shoulder: {euler: [70, -60, 0], seq: ZYX}
  - shoulder: {euler: [-70, -60, 134.41], seq: ZYX}
"""
    result, _ = planned(tmp_path, body)
    arm = ARMS["armctl-4"]
    naive = 1.875 * math.radians(140) / (0.8 * arm.max_velocity[0])  # timing from the end angles alone
    assert result.duration > 1.3 * naive
    speed = np.abs(np.diff(result.check_angles, axis=0)) / np.diff(result.check_times)[:, None]
    assert np.max(speed / arm.max_velocity) <= 1.0 + 1e-6


def test_a_start_pose_away_from_the_first_waypoint_gets_a_lead_in(tmp_path):
    path = tmp_path / "w.yaml"
    path.write_text("arm: armctl-4\nunits: deg\nwaypoints:\n  - shoulder: {euler: [30, 0, 0], seq: ZYX}\n")
    start = np.radians([0, 10, 0, -20])
    result = plan(load_waypoints(path), ARMS["armctl-4"], start=start)
    assert [k.timed_by for k in result.keyframes] == ["start", "limits"]
    np.testing.assert_allclose(result.joint_angles([0.0])[0], start, atol=1e-12)
    # the shoulder goes where the waypoint says; the elbow, not given, keeps its angle
    np.testing.assert_allclose(result.keyframes[-1].angles, np.radians([30, 0, 0, -20]), atol=1e-9)


# the OpenManipulator-X shoulder pitched 20° and rolled 30° about its own upper arm: it points where
# pitch 20° points, but no joint can make the roll, so it misses by exactly 30°
_POINTING = ARMS["openmanipulator-x"].groups["shoulder"].pointing
OMX_ROLLED = rotation.qmul(rotation.from_axis_angle([0, 1, 0], math.radians(20)),
                           rotation.from_axis_angle(_POINTING, math.radians(30))).round(15).tolist()

REFUSALS = [
    ("  - shoulder: {euler: [0, -120, 0], seq: ZYX}\n",
     "armctl-4", 'w.yaml:4: waypoints[0] "#0": joint shoulder_pitch: -120.0° is outside its limits '
                 "[-110.0°, 110.0°]"),
    ("  - tool: [0.5, 0, 0.12]\n", "armctl-4",
     'w.yaml:4: waypoints[0] "#0": tool target unreachable: '),
    ("  - wrist: {angle: 10}\n", "armctl-4",
     'w.yaml:4: waypoints[0] "#0": wrist: the arm armctl-4 has no wrist group (groups: shoulder, elbow)'),
    ("  - shoulder: {angle: 10}\n", "armctl-4",
     'w.yaml:4: waypoints[0] "#0": shoulder: `angle` is for a 1-joint group; shoulder has 3 joints'),
    (f"  - shoulder: {{quat: {OMX_ROLLED}}}\n", "openmanipulator-x",
     'w.yaml:4: waypoints[0] "#0": shoulder: the 2-joint shoulder cannot reach this orientation: it misses '
     "it by 30.00° (tolerance 1.00°)"),
    ("  - elbow: {axis_angle: {axis: [1, 0, 0], angle: 5}}\n", "armctl-4",
     'w.yaml:4: waypoints[0] "#0": elbow: the 1-joint elbow cannot reach this orientation: it misses it by '
     "5.00° (tolerance 1.00°)"),
    ("  - shoulder: {euler: [0, 0, 0], seq: ZYX}\n  - duration: 0.1\n    shoulder: {euler: [90, 0, 0], seq: ZYX}\n",
     "armctl-4", 'w.yaml:5: segment waypoints[0] "#0" → waypoints[1] "#1" (0.1 s): joint shoulder_yaw would '
                 "need 1687°/s, above its limit 180°/s; give this segment at least 0.94 s, or leave its time "
                 "out to have it timed from the limits"),
    ("  - shoulder: {euler: [-140, 0, 0], seq: ZYX}\n  - shoulder: {euler: [140, 0, 0], seq: ZYX}\n",
     "armctl-4", 'w.yaml:5: segment waypoints[0] "#0" → waypoints[1] "#1": joint shoulder_yaw would reach '),
    ("  - time: 2\n    shoulder: {euler: [0, 0, 0], seq: ZYX}\n  - time: 2\n    elbow: {angle: 10}\n",
     "armctl-4", 'w.yaml:6: waypoints[1] "#1": time 2 s leaves no time to get there from waypoints[0] "#0", '
                 "reached at 2 s"),
]


@pytest.mark.parametrize("body, arm, message", REFUSALS, ids=[f"refusal{i}" for i in range(len(REFUSALS))])
def test_refusals_name_the_waypoint_and_say_why(tmp_path, body, arm, message):
    assert refusal(tmp_path, body, arm).startswith(message)


def test_an_unreachable_tool_target_says_by_how_much(tmp_path):
    text = refusal(tmp_path, "  - tool: [0.5, 0, 0.12]\n")
    # shoulder centre (0, 0, 0.12), reach 0.18 + 0.16 = 0.34 m: 0.16 m too far
    assert "is 160.000 mm farther than the arm reaches" in text, text


def test_a_slerp_that_leaves_the_joint_range_is_refused_with_advice(tmp_path):
    text = refusal(tmp_path, "  - shoulder: {euler: [-140, 0, 0], seq: ZYX}\n"
                             "  - shoulder: {euler: [140, 0, 0], seq: ZYX}\n")
    assert "outside its limits [-150.0°, 150.0°]" in text and "add a waypoint between these two" in text


def test_every_bad_waypoint_is_reported_at_once(tmp_path):
    text = refusal(tmp_path, "  - shoulder: {euler: [0, -120, 0], seq: ZYX}\n  - wrist: {angle: 1}\n"
                             "  - tool: [0.9, 0, 0]\n")
    assert [line.split(":")[1] for line in text.splitlines()] == ["4", "5", "6"]


def test_the_design_names_reach_the_planner_and_the_backends_without_loading_them_early():
    code = ("import sys, armctl, armctl.hardware, armctl.planning.planner\n"
            "assert 'mujoco' not in sys.modules and 'dynamixel_sdk' not in sys.modules\n"
            "assert armctl.plan is armctl.planning.plan is armctl.planning.planner.plan\n"
            "from armctl.hardware import MujocoBackend, DynamixelBackend, ProfileBackend\n"
            "from armctl.emulator import VirtualBus\n"
            "assert MujocoBackend.__module__ == 'armctl.hardware.mujoco.backend'\n")
    import subprocess
    import sys

    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO)
    assert result.returncode == 0, result.stderr


def test_the_wave_demo_comment_is_true_euler_interpolation_detours():
    # wave.yaml says: linear ZYX interpolation from up-left to up-right turns 71.2°, the slerp 56.0°,
    # and strays up to 18.8° from the great arc. Checked here with scipy alone.
    from scipy.spatial.transform import Rotation

    a, b = np.array([70, -60, 0.0]), np.array([-70, -60, 134.41])
    t = np.linspace(0, 1, 2001)[:, None]
    euler = Rotation.from_euler("ZYX", a + (b - a) * t, degrees=True)
    turned = np.degrees(np.sum((euler[1:] * euler[:-1].inv()).magnitude()))
    direct = np.degrees((Rotation.from_euler("ZYX", b, degrees=True)
                         * Rotation.from_euler("ZYX", a, degrees=True).inv()).magnitude())
    arc = Slerp([0, 1], Rotation.from_euler("ZYX", [a, b], degrees=True))(np.linspace(0, 1, 501))
    stray = max(np.degrees(np.min((arc * euler[i].inv()).magnitude())) for i in range(0, 2001, 10))
    assert (round(turned, 1), round(direct, 1)) == (71.2, 56.0)
    assert stray == pytest.approx(18.8, abs=0.1)
