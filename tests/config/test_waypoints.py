"""Waypoint files: every documented form, and a table of broken files with their exact messages."""

from __future__ import annotations

import logging
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from armctl.config.waypoints import load_waypoints
from armctl.errors import ConfigError
from conftest import from_scipy, same_rotation_error

REPO = Path(__file__).resolve().parents[2]
DEMOS = sorted((REPO / "configs" / "waypoints").glob("*.yaml"))

# Every form of the example; the table below changes one line of it.
BASE = """\
arm: ../arms/armctl-4.yaml
units: deg
interpolation: slerp
waypoints:
  - name: home
    time: 0
    shoulder: {euler: [0, 0, 0], seq: ZYX}
    elbow: {angle: 0}
  - duration: 2.0
    shoulder: {quat: [0.9239, 0, 0.3827, 0]}
    elbow: {axis_angle: {axis: [0, 1, 0], angle: 60}}
  - duration: 2.0
    shoulder: {azimuth: 30, elevation: 20, roll: 0}
    elbow: {rotvec: [0, 1.2, 0]}
  - tool: [0.22, 0.05, 0.18]
    hold: 0.5
"""


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "w.yaml"
    path.write_text(text)
    return path


def with_line(line: int, new: str | None) -> str:
    lines = BASE.splitlines()
    lines[line - 1] = new
    return "".join(f"{x}\n" for x in lines if x is not None)


def same_rotation(a, b) -> bool:
    return same_rotation_error(a, b) < 1e-12


def test_every_form_of_the_example_reads_to_the_expected_rotations(tmp_path):
    job = load_waypoints(write(tmp_path, BASE))
    assert job.interpolation == "slerp" and job.easing == "minimum-jerk"
    assert job.arm == str((tmp_path.parent / "arms" / "armctl-4.yaml").resolve())
    w = job.waypoints
    assert [x.name for x in w] == ["home", "#1", "#2", "#3"]
    assert (w[0].time, w[1].duration, w[2].duration, w[3].hold) == (0.0, 2.0, 2.0, 0.5)
    assert same_rotation(w[0].groups["shoulder"].orientation, [1, 0, 0, 0])
    assert w[0].groups["elbow"].angle == 0.0
    q = np.array([0.9239, 0, 0.3827, 0])
    assert same_rotation(w[1].groups["shoulder"].orientation, q / np.linalg.norm(q))
    assert same_rotation(w[1].groups["elbow"].orientation,
                         from_scipy(Rotation.from_rotvec([0, math.radians(60), 0])))
    # the seed's convention: q = q_z(azimuth) q_x(elevation) q_y(roll), intrinsic
    expected = from_scipy(Rotation.from_euler("ZXY", [30, 20, 0], degrees=True))
    assert same_rotation(w[2].groups["shoulder"].orientation, expected)
    assert same_rotation(w[2].groups["elbow"].orientation, from_scipy(Rotation.from_rotvec([0, 1.2, 0])))
    np.testing.assert_array_equal(w[3].tool.position, [0.22, 0.05, 0.18])
    assert all(t.frame == "local" for x in w for t in x.groups.values())


def test_radians_and_degrees_give_the_same_waypoints(tmp_path):
    deg = load_waypoints(write(tmp_path, BASE))
    rad_text = BASE.replace("units: deg", "units: rad").replace("angle: 60", f"angle: {math.radians(60)!r}")
    rad_text = rad_text.replace("azimuth: 30, elevation: 20", f"azimuth: {math.radians(30)!r}, "
                                                               f"elevation: {math.radians(20)!r}")
    rad = load_waypoints(write(tmp_path, rad_text))
    for a, b in zip(deg.waypoints, rad.waypoints):
        for group in a.groups:
            assert same_rotation(a.groups[group].orientation, b.groups[group].orientation)


def test_an_unnormalised_quaternion_is_normalised_with_a_warning(tmp_path, caplog):
    path = write(tmp_path, BASE)
    with caplog.at_level(logging.WARNING, logger="armctl"):
        load_waypoints(path)
    assert f"{path}:10: waypoints[1].shoulder.quat: quaternion has norm 1.00003; normalised" in caplog.text


def test_tool_targets_take_options_and_world_frames_are_kept(tmp_path):
    text = BASE.replace("  - tool: [0.22, 0.05, 0.18]",
                        "  - tool: {position: [0.2, 0, 0.1], swivel: 30, elbow: down}")
    text = text.replace("elbow: {rotvec: [0, 1.2, 0]}", "elbow: {rotvec: [0, 1.2, 0], frame: world}")
    job = load_waypoints(write(tmp_path, text))
    tool = job.waypoints[3].tool
    assert (tool.swivel, tool.elbow) == (pytest.approx(math.radians(30)), "down")
    assert job.waypoints[2].groups["elbow"].frame == "world"


def test_a_joints_target_reads_in_the_files_units(tmp_path):
    job = load_waypoints(write(tmp_path, with_line(15, "  - joints: {shoulder_yaw: 30, elbow_pitch: -45}")))
    pins = job.waypoints[3].joints
    assert pins.angles == {"shoulder_yaw": pytest.approx(math.radians(30)),
                           "elbow_pitch": pytest.approx(math.radians(-45))}
    assert pins.line == 15
    assert job.waypoints[3].groups == {} and job.waypoints[3].tool is None


BAD = [
    (with_line(2, "units: degs"), ["w.yaml:2: units: expected one of deg, rad, got 'degs'"]),
    (with_line(3, "interpolation: bezier"),
     ["w.yaml:3: interpolation: expected one of slerp, c1, c2, got 'bezier'"]),
    (with_line(10, "    shoulder: {quat: [0.9239, 0, 0.3827]}"),
     ["w.yaml:10: waypoints[1].shoulder.quat: expected 4 numbers, got 3"]),
    (with_line(10, "    shoulder: {quat: [0, 0, 0, 0]}"),
     ["w.yaml:10: waypoints[1].shoulder.quat: expected a non-zero quaternion (w, x, y, z), got [0, 0, 0, 0]"]),
    (with_line(10, "    shoulder: {quat: [.nan, 0, 0, 1]}"),
     ["w.yaml:10: waypoints[1].shoulder.quat[0]: expected a finite number, got nan"]),
    (with_line(7, "    shoulder: {euler: [0, 0, 0], seq: ZZY}"),
     ["w.yaml:7: waypoints[0].shoulder.seq: expected an Euler sequence such as ZYX (intrinsic) or xyz "
      "(extrinsic), or azimuth-elevation-roll; got 'ZZY'"]),
    (with_line(7, "    shoulder: {euler: [0, 0, 0]}"),
     ["w.yaml:7: waypoints[0].shoulder.seq: required key is missing"]),
    (with_line(9, "  - duration: -1"), ["w.yaml:9: waypoints[1].duration: expected a duration > 0 [s], got -1"]),
    (with_line(9, "  - time: 3\n    duration: 2"),
     ["w.yaml:9: waypoints[1].duration: give either time or duration, not both"]),
    (with_line(12, "  - time: -2"), ["w.yaml:12: waypoints[2].time: expected a time ≥ 0 [s], got -2"]),
    (BASE.replace("  - duration: 2.0\n    shoulder: {azimuth", "  - time: 1.0\n    shoulder: {azimuth")
     .replace("  - duration: 2.0\n    shoulder: {quat", "  - time: 3.0\n    shoulder: {quat"),
     ["w.yaml:12: waypoints[2].time: time 1 s goes backwards (the previous waypoint is at 3 s or later)"]),
    (with_line(8, "    elbow: {angel: 0}"),
     ["w.yaml:8: waypoints[0].elbow: expected exactly one of quat, euler (with seq), axis_angle, rotvec, "
      "azimuth/elevation/roll, angle; got none",
      "w.yaml:8: waypoints[0].elbow.angel: unknown key; did you mean 'angle'? expected one of quat, euler, "
      "axis_angle, rotvec, azimuth, angle, elevation, roll, frame, seq"]),
    (with_line(8, "    elbow: {angle: 0, rotvec: [0, 1, 0]}"),
     ["w.yaml:8: waypoints[0].elbow: expected exactly one of quat, euler (with seq), axis_angle, rotvec, "
      "azimuth/elevation/roll, angle; got rotvec, angle"]),
    (with_line(11, "    elbow: {axis_angle: {axis: [0, 0, 0], angle: 60}}"),
     ["w.yaml:11: waypoints[1].elbow.axis_angle.axis: expected a non-zero axis, got [0, 0, 0]"]),
    (with_line(13, "    shoulder: {azimuth: 30, elevation: 20, roll: 0, frame: body}"),
     ["w.yaml:13: waypoints[2].shoulder.frame: expected one of local, world, got 'body'"]),
    (with_line(15, "  - tool: [0.22, 0.05]"), ["w.yaml:15: waypoints[3].tool: expected 3 numbers, got 2"]),
    (with_line(15, "  - tool: [0.22, 0.05, 0.18]\n    shoulder: {quat: [1, 0, 0, 0]}"),
     ["w.yaml:15: waypoints[3].tool: a tool target sets every group; remove shoulder or the tool target"]),
    (with_line(5, "  - nme: home"),
     ["w.yaml:5: waypoints[0].nme: unknown key; did you mean 'name'? expected one of name, time, duration, "
      "hold, easing, shoulder, elbow, wrist, tool, joints"]),
    (BASE + "  - hold: 0\n", ["w.yaml:17: waypoints[4]: a waypoint needs a group target (shoulder, elbow, "
                              "wrist), a tool target, a joints target, or a hold"]),
    (with_line(15, "  - tool: [0.22, 0.05, 0.18]\n    joints: {elbow_pitch: 10}"),
     ["w.yaml:16: waypoints[3].joints: a tool target sets every joint; remove joints or the tool target"]),
    (with_line(15, "  - joints: {elbow_pitch: ten}"),
     ["w.yaml:15: waypoints[3].joints.elbow_pitch: expected a finite number, got 'ten'"]),
    (with_line(15, "  - joints: {}"),
     ["w.yaml:15: waypoints[3].joints: expected at least one joint: {NAME: ANGLE, ...}"]),
    (with_line(15, "  - joints: [10, 20]"), ["w.yaml:15: waypoints[3].joints: expected a mapping, got a list of 2"]),
    ("arm: x.yaml\nwaypoints: []\n", ["w.yaml:2: waypoints: expected at least 1 waypoint, got 0"]),
    ("arm: x.yaml\n", ["w.yaml:1: waypoints: required key is missing"]),
    ("waypoints:\n  - shoulder: {quat: [1, 0, 0, 0]\n", None),  # YAML syntax: one problem with a line
]


@pytest.mark.parametrize("text, expected", BAD, ids=[f"bad{i}" for i in range(len(BAD))])
def test_bad_files_give_exact_messages(tmp_path, text, expected):
    with pytest.raises(ConfigError) as info:
        load_waypoints(write(tmp_path, text))
    got = [str(p).replace(str(tmp_path) + "/", "") for p in info.value.problems]
    if expected is None:
        assert len(got) == 1 and got[0].startswith("w.yaml:3: YAML syntax error"), got
    else:
        assert sorted(got) == sorted(expected)


def test_every_problem_of_a_file_is_reported(tmp_path):
    text = with_line(2, "units: degs").replace("quat: [0.9239, 0, 0.3827, 0]", "quat: [1, 0, 0]")
    text = text.replace("  - duration: 2.0\n    shoulder: {azimuth", "  - duration: -2\n    shoulder: {azimuth")
    with pytest.raises(ConfigError) as info:
        load_waypoints(write(tmp_path, text))
    lines = [p.line for p in info.value.problems]
    assert lines == [2, 10, 12]


@pytest.mark.parametrize("path", DEMOS, ids=[p.stem for p in DEMOS])
def test_the_demo_files_read(path):
    job = load_waypoints(path)
    assert job.waypoints and job.arm is not None
