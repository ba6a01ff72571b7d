"""The planner refuses what collides — a waypoint's pose, any sample of a segment — naming the
place, the time, the two parts and the distance; the move from where the arm is may leave a
resting contact; a tool target with a free swivel takes a clear one when the default collides."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from armctl.config.obstacles import Obstacle
from armctl.config.waypoints import load_waypoints
from armctl.errors import PlanningError
from armctl.kinematics.arm import Arm
from armctl.planning.planner import collision_checker, plan
from armctl.scene.model import mujoco_fk
from test_planner import ARMS, planned, refusal

ARM4 = ARMS["armctl-4"]
HOME = "  - shoulder: {quat: [1, 0, 0, 0]}\n    elbow: {angle: 0}\n"
STAY = HOME + "  - hold: 0.5\n"


def test_a_waypoint_in_the_table_is_refused_with_parts_and_depth(tmp_path):
    # the case: shoulder pitched 30° down, the elbow 28.6° more: the cap 118.6 mm below the table
    body = HOME + "  - shoulder: {quat: [0.96592583, 0, 0.25881905, 0]}\n    elbow: {rotvec: [0, 0.5, 0]}\n"
    assert refusal(tmp_path, body) == ('w.yaml:6: waypoints[1] "#1": this pose collides: forearm and table '
                                       'overlap by 118.6 mm (clearance 5.0 mm)')


def test_a_segment_that_dips_into_the_table_is_refused_at_its_first_sample_there(tmp_path):
    # upper arm level: the forearm's cap comes within 5 mm of the table once 0.16 sin(e) > 0.103 m,
    # e > 40.07°; the elbow turns 30° -> 145° linearly in 2 s, so from t = 0.1751 s: sample 0.180 s,
    # e = 40.35°, 4.4 mm
    body = "  - elbow: {angle: 30}\n  - duration: 2\n    elbow: {angle: 145}\n    easing: linear\n"
    assert refusal(tmp_path, body) == (
        'w.yaml:5: segment waypoints[0] "#0" → waypoints[1] "#1": at t = 0.18 s forearm and table come '
        'within 4.4 mm, inside the clearance 5.0 mm; add a waypoint that steers around it')


def test_obstacles_of_both_files_are_checked_by_name(tmp_path):
    # the forearm's top at rest is 0.132 m high; the mug's bottom 0.136 m: a 4 mm gap
    mug = "obstacles:\n  - name: coffee_mug\n    cylinder: {center: [0.26, 0, 0.156], radius: 0.02, height: 0.04}\n"
    assert refusal(tmp_path, STAY, head=mug) == (
        'w.yaml:7: waypoints[0] "#0": this pose collides: forearm and coffee_mug come within 4.0 mm, '
        'inside the clearance 5.0 mm')
    planned(tmp_path, STAY, head=mug + "clearance: 0.003\n")  # the waypoint file's clearance decides
    lamp = Obstacle("lamp", "sphere", (0.1, 0, 0.2), (0.06,))  # 0.2 - 0.06 - 0.132: 8 mm above the upper arm
    arm = Arm.from_config(replace(ARM4.spec, obstacles=(lamp,), clearance=0.01))
    path = tmp_path / "w.yaml"
    path.write_text("arm: armctl-4\nunits: deg\nwaypoints:\n" + STAY)
    with pytest.raises(PlanningError, match=r'waypoints\[0\] "#0": this pose collides: upper_arm and lamp come '
                                            r'within 8\.0 mm, inside the clearance 10\.0 mm'):
        plan(load_waypoints(path), arm)


def test_the_move_from_a_pose_resting_on_the_table_may_leave_it(tmp_path):
    pitch = math.asin((0.12 - 0.012 + 0.0002) / 0.34)  # the straight arm's tool cap 0.2 mm into the table
    resting = np.array([0.0, pitch, 0.0, 0.0])
    checker = collision_checker(ARM4)
    assert checker.contacts(resting)[0].bodies == "forearm and table"
    _, path = planned(tmp_path, STAY)
    result = plan(load_waypoints(path), ARM4, start=resting)
    assert result.keyframes[0].timed_by == "start"
    # the same pose as a waypoint of the file is refused
    body = f"  - shoulder: {{euler: [0, {math.degrees(pitch)!r}, 0], seq: ZYX}}\n    elbow: {{angle: 0}}\n" + HOME
    assert "forearm and table overlap by 0.2 mm" in refusal(tmp_path, body)


def test_a_tool_target_swivels_its_elbow_around_an_obstacle(tmp_path):
    target = [0.25, 0.0, 0.10]
    default = ARM4.ik_position(target, previous=np.zeros(4), swivel=0.0)
    elbow = mujoco_fk(ARM4.spec, default).positions[0, 3]  # where the elbow would be at swivel 0
    head = f"obstacles:\n  - name: lamp\n    sphere: {{center: {elbow.tolist()}, radius: 0.02}}\n"
    body = HOME + f"  - tool: {target}\n"
    result, path = planned(tmp_path, body, head=head)
    chosen = result.keyframes[-1].angles
    np.testing.assert_allclose(mujoco_fk(ARM4.spec, chosen).positions[0, -1], target, atol=1e-6)
    job = load_waypoints(path)
    assert collision_checker(ARM4, job.obstacles).contacts(chosen) == []
    assert np.linalg.norm(mujoco_fk(ARM4.spec, chosen).positions[0, 3] - elbow) > 0.02 + 0.012
    # a swivel the file fixes is kept, and refused
    fixed = HOME + f"  - tool: {{position: {target}, swivel: 0}}\n"
    assert refusal(tmp_path, fixed, head=head).endswith("leave out swivel to let armctl search for a clear pose")
    # an obstacle on the target itself: no swivel helps, and the planner says so
    boxed = f"obstacles:\n  - name: crate\n    sphere: {{center: {target}, radius: 0.02}}\n"
    message = refusal(tmp_path, body, head=boxed)
    assert "forearm and crate overlap by" in message
    assert message.endswith("no swivel within ±180° keeps the arm clear")


class Watched:
    """A MujocoBackend recording the simulation's own contacts after every step it takes."""

    def __new__(cls, spec):
        from armctl.hardware.mujoco.backend import MujocoBackend

        class Watching(MujocoBackend):
            deepest = np.inf  # [m] the most negative contact distance MuJoCo found

            def _wait_until(self, t):
                super()._wait_until(t)
                data = self.data
                for contact in data.contact[:data.ncon]:
                    Watching.deepest = min(Watching.deepest, float(contact.dist))

        return Watching(spec)


ANGLE = st.integers(-12, 12).map(lambda k: 10 * k)  # [deg]


@settings(max_examples=12, suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(st.lists(st.tuples(ANGLE, st.integers(-9, 6).map(lambda k: 10 * k), st.integers(-6, 6).map(lambda k: 10 * k),
                          ANGLE), min_size=1, max_size=3))
def test_no_accepted_plan_touches_the_table_or_itself_in_simulation(tmp_path_factory, targets):
    from armctl.control.loop import run

    body = HOME + "".join(f"  - shoulder: {{euler: [{yaw}, {pitch}, {roll}], seq: ZYX}}\n    elbow: {{angle: {e}}}\n"
                          for yaw, pitch, roll, e in targets) + HOME
    path = tmp_path_factory.mktemp("random") / "w.yaml"
    path.write_text(f"arm: armctl-4\nunits: deg\nwaypoints:\n{body}")
    try:
        result = plan(load_waypoints(path), ARM4)
    except PlanningError:
        assume(False)
    backend = Watched(ARM4.spec)
    summary = run(result, ARM4, backend, rate=100.0)
    assert summary.cycles == summary.planned_cycles
    assert backend.deepest == np.inf, f"MuJoCo found a contact {backend.deepest * 1e3:.2f} mm deep"


def test_a_planar_arm_pitches_its_tool_clear_of_an_obstacle(tmp_path):
    # OpenManipulator-X level at (0.2, 0, 0.1): its hand's capsule bottom is 0.088 m high; a cup
    # 2 mm below it is inside the clearance, so a free tool pitch turns the hand away
    head = "obstacles:\n  - name: cup\n    sphere: {center: [0.137, 0, 0.066], radius: 0.02}\n"
    home = "  - shoulder: {quat: [1, 0, 0, 0]}\n    elbow: {angle: 0}\n    wrist: {angle: 0}\n"
    result, path = planned(tmp_path, home + "  - tool: [0.2, 0, 0.1]\n", arm="openmanipulator-x", head=head)
    arm = ARMS["openmanipulator-x"]
    chosen = result.keyframes[-1].angles
    np.testing.assert_allclose(mujoco_fk(arm.spec, chosen).positions[0, -1], [0.2, 0, 0.1], atol=1e-6)
    assert abs(np.sum(chosen[1:])) > np.radians(5)  # not level any more
    assert collision_checker(arm, load_waypoints(path).obstacles).contacts(chosen) == []
    fixed = home + "  - tool: {position: [0.2, 0, 0.1], tool_pitch: 0}\n"
    assert refusal(tmp_path, fixed, arm="openmanipulator-x", head=head) == (
        'w.yaml:10: waypoints[1] "#1": this pose collides: hand and cup come within 2.0 mm, inside the clearance '
        '5.0 mm; leave out tool_pitch to let armctl search for a clear pose')
