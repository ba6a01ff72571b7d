"""The planner's bounds: valid files that were refused, motions too long to plan, and check
samples per segment bounded whatever its duration (memory and time linear in the plan)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from armctl.config import load_arm
from armctl.config import waypoints as waypoint_files
from armctl.config.waypoints import load_waypoints
from armctl.errors import ConfigError, PlanningError
from armctl.kinematics.arm import Arm
from armctl.planning.planner import MAX_DURATION, plan

ARM = Arm.from_config(load_arm("armctl-4"))
FIRST = "  - name: a\n    time: 0\n    shoulder: {euler: [0, -30, 0], seq: ZYX}\n    elbow: {angle: -20}\n"


def job(tmp_path: Path, body: str, head: str = "") -> waypoint_files.WaypointFile:
    path = tmp_path / "w.yaml"
    path.write_text(f"arm: armctl-4\nunits: deg\n{head}waypoints:\n{body}")
    return load_waypoints(path)


def test_a_one_waypoint_file_holds_its_pose(tmp_path):
    result = plan(job(tmp_path, FIRST), ARM)
    assert [k.timed_by for k in result.keyframes] == ["file", "hold"]
    assert result.duration == pytest.approx(0.25)
    np.testing.assert_allclose(result.check_angles, result.keyframes[0].angles[None].repeat(2, 0))


def test_a_target_exactly_at_a_joint_limit_is_not_refused_for_round_off(tmp_path):
    # yaw 150° is shoulder_yaw's upper limit; the Euler -> quaternion -> IK round trip came back 4e-16 rad past it
    result = plan(job(tmp_path, FIRST + "  - name: b\n    duration: 2\n    shoulder: {euler: [150, -61.38, -43.78], "
                                        "seq: ZYX}\n    elbow: {angle: -20}\n"), ARM)
    assert result.keyframes[-1].angles[0] == ARM.upper[0]
    assert np.all(result.check_angles <= ARM.upper) and np.all(result.check_angles >= ARM.lower)


@pytest.mark.parametrize("hold", ["1.0e+6", "86401"])
def test_a_motion_longer_than_a_day_is_refused_before_anything_is_sampled(tmp_path, hold):
    with pytest.raises(PlanningError, match=rf"\.yaml:\d+: waypoints\[0\] \"a\".*: the motion would last .* h; "
                                            rf"at most {MAX_DURATION / 3600:g} h"):
        plan(job(tmp_path, FIRST.replace("    time: 0\n", f"    time: 0\n    hold: {hold}\n")), ARM)


def test_an_arm_too_slow_to_finish_in_a_day_is_refused(tmp_path):
    arm_file = tmp_path / "slow.yaml"
    arm_file.write_text((Path(__file__).resolve().parents[2] / "configs" / "arms" / "armctl-4.yaml").read_text()
                        .replace("max_velocity: 180 ", "max_velocity: 1.0e-6 ", 1))
    slow_arm = Arm.from_config(load_arm(arm_file))
    with pytest.raises(PlanningError, match=r"\.yaml:\d+: waypoints\[1\] \"b\": the motion would last"):
        plan(job(tmp_path, FIRST + "  - name: b\n    shoulder: {euler: [30, -30, 0], seq: ZYX}\n"), slow_arm)


def test_a_long_slow_segment_is_checked_as_densely_as_a_short_one_at_most(tmp_path):
    result = plan(job(tmp_path, FIRST + "  - name: b\n    duration: 3600\n    shoulder: {euler: [30, -30, 0], "
                                        "seq: ZYX}\n"), ARM)
    assert len(result.check_times) <= 4001
    assert result.duration == 3600.0


def test_a_hold_is_checked_at_its_two_ends(tmp_path):
    moving = plan(job(tmp_path, FIRST + "  - name: b\n    duration: 1\n    elbow: {angle: -40}\n"), ARM)
    held = plan(job(tmp_path, FIRST + "  - name: b\n    duration: 1\n    elbow: {angle: -40}\n    hold: 600\n"), ARM)
    assert len(held.check_times) == len(moving.check_times) + 1


def test_more_waypoints_than_the_bound_are_refused_at_the_list(tmp_path, monkeypatch):
    monkeypatch.setattr(waypoint_files, "MAX_WAYPOINTS", 3)
    body = FIRST + "".join(f"  - name: w{i}\n    elbow: {{angle: {-20 - i}}}\n" for i in range(3))
    with pytest.raises(ConfigError, match=r"w\.yaml:4: waypoints: expected at most 3 waypoints, got 4"):
        job(tmp_path, body)


def test_planning_time_grows_linearly_in_check_samples(tmp_path):
    """Not a timing test: the number of check samples, which sets the planner's work and memory,
    is proportional to the number of segments (each bounded), not to their product."""
    def samples(count):
        body = FIRST + "".join(f"  - name: w{i}\n    duration: 0.5\n    elbow: {{angle: {-20 - 10 * (i % 2)}}}\n"
                               for i in range(count))
        return len(plan(job(tmp_path, body), ARM).check_times)
    assert samples(40) == pytest.approx(4 * samples(10), rel=0.05)


def test_a_limit_error_is_said_once_at_the_waypoint_that_breaks_it(tmp_path):
    body = (FIRST + "  - name: too far\n    elbow: {angle: 500}\n"
            "  - name: shoulder only\n    shoulder: {euler: [10, -30, 0], seq: ZYX}\n"
            "  - name: shoulder again\n    shoulder: {euler: [20, -30, 0], seq: ZYX}\n")
    with pytest.raises(PlanningError) as caught:
        plan(job(tmp_path, body), ARM)
    lines = str(caught.value).splitlines()
    assert len(lines) == 1 and '"too far"' in lines[0] and "elbow_pitch" in lines[0], lines


def test_a_segment_still_too_fast_after_the_last_round_of_stretching_is_named():
    from armctl.cli.common import load_job
    from armctl.planning.planner import PlanOptions

    job, spec = load_job(str(Path(__file__).resolve().parents[2] / "configs" / "waypoints" / "wave.yaml"), None)
    with pytest.raises(PlanningError, match=r"wave\.yaml:\d+: segment waypoints\[1\] \"up-left\" → waypoints\[2\] .*: "
                                            r"its joint speeds stay above their limits after 1 round of stretching it"):
        plan(job, Arm.from_config(spec), options=PlanOptions(stretch_rounds=1))  # wave's needs two


@pytest.mark.parametrize("field, said", [
    ("hold: 1.0e-310", 'its hold would last 1e-310 s; at least 1 ms'),
    ("duration: 0.0005", 'the segment from waypoints[0] "a" would last 0.0005 s; at least 1 ms'),
    ("time: 0.0002", 'the segment from waypoints[0] "a" would last 0.0002 s; at least 1 ms'),
])
def test_a_segment_or_hold_shorter_than_a_control_cycle_is_refused_at_its_line(tmp_path, field, said):
    """Found by fuzzing: `duration: 1e-310` gave two equal keyframe times and an error without a line."""
    with pytest.raises(PlanningError) as refused:
        plan(job(tmp_path, FIRST + f"  - name: b\n    elbow: {{angle: 10}}\n    {field}\n"), ARM)
    assert re.search(r"\.yaml:\d+: waypoints\[1\] \"b\": " + re.escape(said), str(refused.value)), str(refused.value)
