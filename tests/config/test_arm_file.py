"""Arm files: presets, units, every kind of bad file with its exact message, find_arm."""

from __future__ import annotations

import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from armctl.config.arm import ArmSpec, BusSpec, JointSpec, ServoSpec
from armctl.config import find_arm, load_arm
from armctl.config.arm_file import preset_names, presets_dir
from armctl.config.yaml_reader import parse_yaml
from armctl.config.yamltree import Mapping, Problems, text
from armctl.dynamixel import baud
from armctl.errors import ConfigError

REPO = Path(__file__).resolve().parents[2]
PRESETS = REPO / "configs" / "arms"

# A small valid arm; the bad-file table below changes one line of it (line numbers matter).
BASE = """\
name: t
units: deg
bus: {protocol: 2.0, baudrate: 1000000}
joints:
  - name: yaw
    group: shoulder
    axis: [0, 0, 1]
    origin: [0, 0, 0.06]
    limits: [-150, 150]
    max_velocity: 180
    servo: {id: 1, model: XM430-W350, offset: 0, direction: 1}
  - name: elbow
    group: elbow
    axis: [0, 1, 0]
    origin: [0.15, 0, 0]
    limits: [-145, 145]
    max_velocity: 180
    servo: {id: 2, model: XM430-W350}
tool: [0.16, 0, 0]
"""


def with_lines(changes: dict[int, str | None]) -> str:
    """BASE with each 1-based line in `changes` replaced by its text (None deletes the line)."""
    lines: list[str | None] = list(BASE.splitlines())
    for line, new in changes.items():
        lines[line - 1] = new
    return "".join(f"{line}\n" for line in lines if line is not None)


def with_line(line: int, new: str | None) -> str:
    return with_lines({line: new})


def problems_of(tmp_path: Path, content: str) -> list[str]:
    """Load `content` as an arm file; the ConfigError's lines with the file name cut off."""
    path = tmp_path / "arm.yaml"
    path.write_text(content)
    with pytest.raises(ConfigError) as caught:
        load_arm(path)
    lines = str(caught.value).splitlines()
    assert all(line.startswith(f"{path}:") or line.startswith(f"{path}: ") for line in lines)
    assert len(caught.value.problems) == len(lines)
    return [line[len(str(path)) + 1 :] for line in lines]


def joint_text(name: str, group: str, servo_id: int) -> str:
    return (f"  - {{name: {name}, group: {group}, axis: [0, 1, 0], origin: [0.1, 0, 0], "
            f"limits: [-90, 90], max_velocity: 90, servo: {{id: {servo_id}, model: XM430-W350}}}}\n")


def chain_text(*groups: str) -> str:
    joints = "".join(joint_text(f"j{i}", g, i + 1) for i, g in enumerate(groups))
    return f"name: c\nunits: deg\njoints:\n{joints}tool: [0.1, 0, 0]\n"


# -- presets -------------------------------------------------------------------------


PRESET_EXPECTED = {
    "armctl-4": ({"shoulder": ("shoulder_yaw", "shoulder_pitch", "shoulder_roll"),
                  "elbow": ("elbow_pitch",)}, (1, 2, 3, 4)),
    "armctl-6": ({"shoulder": ("shoulder_yaw", "shoulder_pitch", "shoulder_roll"),
                  "elbow": ("elbow_pitch",), "wrist": ("wrist_pitch", "wrist_roll")}, (1, 2, 3, 4, 5, 6)),
    "openmanipulator-x": ({"shoulder": ("waist_yaw", "shoulder_pitch"), "elbow": ("elbow_pitch",),
                           "wrist": ("wrist_pitch",)}, (11, 12, 13, 14)),
}


def test_the_presets_are_the_three_files():
    assert preset_names() == ("armctl-4", "armctl-6", "openmanipulator-x")
    assert presets_dir().resolve() == PRESETS.resolve()


@pytest.mark.parametrize("name", sorted(PRESET_EXPECTED))
def test_preset_loads_with_its_joints_ids_and_groups(name):
    groups, ids = PRESET_EXPECTED[name]
    arm = load_arm(find_arm(name))
    assert arm.name == name
    assert {g: tuple(j.name for j in js) for g, js in arm.groups.items()} == groups
    assert arm.servo_ids == ids
    assert arm.bus == BusSpec(protocol=2.0, baudrate=1_000_000)
    assert arm.torque_off_on_exit is True
    assert arm.source == find_arm(name)


@pytest.mark.parametrize("name", sorted(PRESET_EXPECTED))
def test_preset_values_are_the_files_numbers_in_si(name):
    """Reference: the same file read by plain yaml.safe_load, scaled by hand."""
    raw = yaml.safe_load(find_arm(name).read_text())
    arm = load_arm(find_arm(name))
    k = math.pi / 180 if raw["units"] == "deg" else 1.0
    np.testing.assert_allclose(arm.tool, raw["tool"])
    for joint, src in zip(arm.joints, raw["joints"], strict=True):
        np.testing.assert_allclose(joint.axis, np.array(src["axis"]) / np.linalg.norm(src["axis"]))
        np.testing.assert_allclose(joint.origin, src["origin"])
        np.testing.assert_allclose(joint.limits, np.array(src["limits"]) * k)
        assert joint.max_velocity == pytest.approx(src["max_velocity"] * k)
        assert joint.max_acceleration == pytest.approx(src.get("max_acceleration", 20.0 / k) * k)
        assert joint.servo == ServoSpec(src["servo"]["id"], src["servo"]["model"],
                                        src["servo"].get("offset", 0) * k, src["servo"].get("direction", 1))


def test_armctl4_geometry_is_the_issue_text():
    arm = load_arm(find_arm("armctl-4"))
    axes = [tuple(j.axis) for j in arm.joints]
    assert axes == [(0, 0, 1), (0, 1, 0), (1, 0, 0), (0, 1, 0)]
    assert [tuple(j.origin) for j in arm.joints] == [(0, 0, 0.08), (0, 0, 0.04), (0.03, 0, 0), (0.15, 0, 0)]
    assert tuple(arm.tool) == (0.16, 0, 0)
    assert np.degrees(arm.limits[:, 1]).round(6).tolist() == [150, 110, 150, 145]
    assert {j.servo.model for j in arm.joints} == {"XM430-W350"}


def test_openmanipulator_numbers_are_robotis_urdf():
    arm = load_arm(find_arm("openmanipulator-x"))
    assert [tuple(j.origin) for j in arm.joints] == [(0.012, 0, 0.017), (0, 0, 0.0595),
                                                     (0.024, 0, 0.128), (0.124, 0, 0)]
    assert arm.limits.tolist() == [[-3.14, 3.14], [-1.5, 1.5], [-1.5, 1.4], [-1.7, 1.97]]
    assert tuple(arm.tool) == (0.126, 0, 0)


# -- units -----------------------------------------------------------------------------


def test_deg_and_rad_files_give_the_same_spec(tmp_path):
    deg = tmp_path / "deg.yaml"
    rad = tmp_path / "rad.yaml"
    deg.write_text(BASE.replace("model: XM430-W350}", "model: XM430-W350, offset: 10, direction: -1}")
                   .replace("max_velocity: 180\n    servo: {id: 2",
                            "max_velocity: 180\n    max_acceleration: 600\n    servo: {id: 2"))
    r = math.radians
    rad.write_text(deg.read_text().replace("units: deg", "units: rad")
                   .replace("[-150, 150]", f"[{r(-150)!r}, {r(150)!r}]")
                   .replace("[-145, 145]", f"[{r(-145)!r}, {r(145)!r}]")
                   .replace("max_velocity: 180", f"max_velocity: {r(180)!r}")
                   .replace("max_acceleration: 600", f"max_acceleration: {r(600)!r}")
                   .replace("offset: 10", f"offset: {r(10)!r}"))
    a, b = load_arm(deg), load_arm(rad)
    for ja, jb in zip(a.joints, b.joints, strict=True):
        assert ja.limits == pytest.approx(jb.limits, rel=1e-15)
        assert (ja.max_velocity, ja.max_acceleration) == pytest.approx((jb.max_velocity, jb.max_acceleration))
        assert (ja.servo.id, ja.servo.model, ja.servo.direction) == (jb.servo.id, jb.servo.model,
                                                                     jb.servo.direction)
        assert ja.servo.offset == pytest.approx(jb.servo.offset, rel=1e-15)
    assert a.joints[1].servo.offset == pytest.approx(math.radians(10))
    assert a.joints[1].max_acceleration == pytest.approx(math.radians(600))
    assert a.joints[0].max_acceleration == 20.0  # the default is SI, whatever the units


@settings(max_examples=40, deadline=None)
@given(lower=st.floats(-170, -1), upper=st.floats(1, 170), speed=st.floats(0.5, 270),
       offset=st.floats(-9, 9), direction=st.sampled_from([1, -1]), units=st.sampled_from(["deg", "rad"]))
def test_round_trip_of_angles(tmp_path_factory, lower, upper, speed, offset, direction, units):
    k = math.pi / 180 if units == "deg" else 1.0
    if units == "rad":  # same angles, written in radians
        lower, upper, speed, offset = (math.radians(v) for v in (lower, upper, speed, offset))
    path = tmp_path_factory.mktemp("rt") / "arm.yaml"
    path.write_text(BASE.replace("units: deg", f"units: {units}")
                    .replace("[-150, 150]", f"[{lower!r}, {upper!r}]")
                    .replace("max_velocity: 180\n    servo: {id: 1",
                             f"max_velocity: {speed!r}\n    servo: {{id: 1")
                    .replace("offset: 0, direction: 1", f"offset: {offset!r}, direction: {direction}"))
    if units == "rad":  # the other joint too
        path.write_text(path.read_text().replace("[-145, 145]", "[-2.5, 2.5]")
                        .replace("max_velocity: 180", "max_velocity: 3"))
    joint = load_arm(path).joints[0]
    assert joint.limits == pytest.approx((lower * k, upper * k))
    assert joint.max_velocity == pytest.approx(speed * k)
    assert joint.servo.offset == pytest.approx(offset * k)
    assert joint.servo.direction == direction


# -- bad files: exact messages -----------------------------------------------------

MODELS = "XL330-M077, XL330-M288, XL430-W250, XC430-W150, XM430-W210, XM430-W350, XM540-W150, " \
         "XM540-W270, XH430-W350"
JOINT_KEYS = "name, group, axis, origin, limits, max_velocity, max_acceleration, servo"

BAD_LINES = [
    (7, "    axis: [0, 0]", ["7: joints[0].axis: expected 3 numbers, got 2"]),
    (7, "    axis: 1", ["7: joints[0].axis: expected a list of 3 numbers, got 1"]),
    (7, "    axis: [0, 0, zero]", ["7: joints[0].axis[2]: expected a finite number, got 'zero'"]),
    (7, "    axis: [0, 0, .nan]", ["7: joints[0].axis[2]: expected a finite number, got nan"]),
    (14, "    axis: [0, 0, 0]", ["14: joints[1].axis: expected a non-zero axis, got [0, 0, 0]"]),
    (8, "    origin:", ["8: joints[0].origin: expected a list of 3 numbers, got nothing (null)"]),
    (9, "    limits: [150, -150]", ["9: joints[0].limits: expected lower < upper, got [150 deg, -150 deg]"]),
    (9, "    limits: [10, 10]", ["9: joints[0].limits: expected lower < upper, got [10 deg, 10 deg]"]),
    (9, "    limits: [-190, 190]",
     ["9: joints[0].limits: expected limits the servo can reach (ticks 0..4095), got [-190 deg, 190 deg]"
      " -> ticks -114..4210 with offset 0 deg, direction 1"]),
    (11, "    servo: {id: 1, model: XM430-W350, offset: 40}",
     ["9: joints[0].limits: expected limits the servo can reach (ticks 0..4095), got [-150 deg, 150 deg]"
      " -> ticks 796..4210 with offset 40 deg, direction 1"]),
    (10, "    max_velocity: fast", ["10: joints[0].max_velocity: expected a finite number, got 'fast'"]),
    (10, "    max_velocity: -5", ["10: joints[0].max_velocity: expected a positive number, got -5 deg/s"]),
    (10, "    max_velocity: 300",
     ["10: joints[0].max_velocity: expected at most 276 deg/s (the XM430-W350 no-load speed at 12 V), "
      "got 300 deg/s"]),
    (10, "    max_acceleration: 0",
     ["5: joints[0].max_velocity: required key is missing",
      "10: joints[0].max_acceleration: expected a positive number, got 0 deg/s^2"]),
    (11, "    servo: {id: 300, model: XM430-W350}", ["11: joints[0].servo.id: expected an id in 0..252, got 300"]),
    (11, "    servo: {id: -1, model: XM430-W350}", ["11: joints[0].servo.id: expected an id in 0..252, got -1"]),
    (11, "    servo: {id: 1.5, model: XM430-W350}", ["11: joints[0].servo.id: expected an integer, got 1.5"]),
    (11, "    servo: {id: true, model: XM430-W350}", ["11: joints[0].servo.id: expected an integer, got true"]),
    (11, "    servo: {id: 1, model: XM430-W999}",
     [f"11: joints[0].servo.model: expected a servo model: one of {MODELS}, got 'XM430-W999'"]),
    (11, "    servo: {id: 1, model: XM430-W350, direction: 0}",
     ["11: joints[0].servo.direction: expected 1 or -1, got 0"]),
    (11, "    servo: {id: 1, model: XM430-W350, offset: x}",
     ["11: joints[0].servo.offset: expected a finite number, got 'x'"]),
    (11, "    servo: {id: 1, model: XM430-W350, gear: 2}",
     ["11: joints[0].servo.gear: unknown key; expected one of id, model, offset, direction"]),
    (11, "    servo: {model: XM430-W350}", ["11: joints[0].servo.id: required key is missing"]),
    (11, "    servo: 1", ["11: joints[0].servo: expected a mapping, got 1"]),
    (11, None, ["5: joints[0].servo: required key is missing"]),
    (6, "    group: hip", ["6: joints[0].group: expected one of shoulder, elbow, wrist, got 'hip'"]),
    (5, "  - name: ''", ["5: joints[0].name: expected a non-empty text, got ''"]),
    (2, "units: grad", ["2: units: expected one of deg, rad, got 'grad'"]),
    (2, None, ["1: units: required key is missing"]),
    (1, "name: !thing t", ["1: name: expected a non-empty text, got a value tagged !thing"]),
    (12, "  - name: yaw", ["12: joints[1].name: duplicate joint name 'yaw' (also joints[0])"]),
    (18, "    servo: {id: 1, model: XM430-W350}", ["18: joints[1].servo.id: duplicate servo id 1 (also joints[0])"]),
    (10, "    max_velocty: 180",
     ["5: joints[0].max_velocity: required key is missing",
      f"10: joints[0].max_velocty: unknown key; did you mean 'max_velocity'? expected one of {JOINT_KEYS}"]),
    (19, None, ["1: tool: required key is missing"]),
    (19, "tool: [0.16, 0, 'x']", ["19: tool[2]: expected a finite number, got 'x'"]),
    (19, "tol: [0.16, 0, 0]",
     ["1: tool: required key is missing",
      "19: tol: unknown key; did you mean 'tool'? expected one of name, description, units, bus, "
      "torque_off_on_exit, joints, tool, link_radius, clearance, obstacles, poses"]),
    (3, "bus: {protocol: 1.0}", ["3: bus.protocol: expected one of 2.0, got 1.0"]),
    (3, "bus: {baudrate: 123}",
     ["3: bus.baudrate: expected one of 9600, 57600, 115200, 1000000, 2000000, 3000000, 4000000, got 123"]),
    (3, "bus: {baudrate: 4500000}",  # in the e-manual's table, but dynamixel-sdk cannot open it
     ["3: bus.baudrate: expected one of 9600, 57600, 115200, 1000000, 2000000, 3000000, 4000000, "
      "got 4500000"]),
    (3, "bus: {baudrate: 1000000, port: /dev/ttyUSB0}",
     ["3: bus.port: unknown key; expected one of protocol, baudrate"]),
    (3, "bus: 1000000", ["3: bus: expected a mapping, got 1000000"]),
    (3, "torque_off_on_exit: 1", ["3: torque_off_on_exit: expected true or false, got 1"]),
    (3, "description: [a]", ["3: description: expected a non-empty text, got a list of 1"]),
    (6, "    name: again", ["6: joints[0].name: duplicate key (first at line 5)",
                           "5: joints[0].group: required key is missing"]),
]


@pytest.mark.parametrize(("line", "new", "expected"), BAD_LINES, ids=[str(b[1]) for b in BAD_LINES])
def test_bad_file_gives_exact_problems(tmp_path, line, new, expected):
    got = problems_of(tmp_path, with_line(line, new))
    assert got == sorted(expected, key=lambda p: int(p.split(":")[0]))


def test_a_model_that_cannot_run_at_the_bus_baud_rate(tmp_path, monkeypatch):
    # Were dynamixel-sdk to open 4.5 Mbps, the XM430 could run at it and the XL330 still not.
    monkeypatch.setattr(baud, "SDK_BAUD_RATES", baud.SDK_BAUD_RATES | {4_500_000})
    content = with_line(3, "bus: {baudrate: 4500000}").replace("{id: 2, model: XM430-W350}",
                                                                 "{id: 2, model: XL330-M288}")
    assert problems_of(tmp_path, content) == [
        "18: joints[1].servo.model: XL330-M288 cannot run at 4500000 baud; it can run at 9600, 57600, "
        "115200, 1000000, 2000000, 3000000, 4000000"]
    path = tmp_path / "xm430.yaml"
    path.write_text(with_line(3, "bus: {baudrate: 4500000}"))
    assert load_arm(path).bus.baudrate == 4_500_000


def test_rad_file_messages_are_in_radians(tmp_path):
    content = with_line(2, "units: rad").replace("[-150, 150]", "[2, 1]").replace("[-145, 145]", "[-1, 1]")
    content = content.replace("max_velocity: 180", "max_velocity: 3")
    assert problems_of(tmp_path, content) == ["9: joints[0].limits: expected lower < upper, got [2 rad, 1 rad]"]


def test_unusable_units_still_checks_what_needs_no_unit(tmp_path):
    content = with_line(2, "units: grad").replace("[-150, 150]", "[150, -150]")
    assert problems_of(tmp_path, content) == ["2: units: expected one of deg, rad, got 'grad'",
                                              "9: joints[0].limits: expected lower < upper, got [150, -150]"]


def test_groups_must_be_contiguous(tmp_path):
    assert problems_of(tmp_path, chain_text("shoulder", "elbow", "shoulder")) == [
        "6: joints[2].group: expected the joints of group 'shoulder' to be contiguous in the chain, "
        "but joints[1] (j1) is in group 'elbow'"]


def test_a_group_has_at_most_three_joints(tmp_path):
    assert problems_of(tmp_path, chain_text("shoulder", "shoulder", "shoulder", "shoulder", "elbow")) == [
        "7: joints[3].group: expected at most 3 joints in group 'shoulder', this is the 4th"]


def test_a_chain_of_groups_in_any_order_loads(tmp_path):
    path = tmp_path / "arm.yaml"
    path.write_text(chain_text("elbow", "shoulder", "shoulder", "wrist", "wrist", "wrist"))
    assert list(load_arm(path).groups) == ["elbow", "shoulder", "wrist"]


def test_joints_must_be_a_nonempty_list(tmp_path):
    assert problems_of(tmp_path, "name: t\nunits: deg\njoints: []\ntool: [0, 0, 0]\n") == [
        "3: joints: expected at least 1 joint, got 0"]
    assert problems_of(tmp_path, "name: t\nunits: deg\njoints: {a: 1}\ntool: [0, 0, 0]\n") == [
        "3: joints: expected a list of joints, got a mapping"]
    assert problems_of(tmp_path, "name: t\nunits: deg\njoints: [3]\ntool: [0, 0, 0]\n") == [
        "3: joints[0]: expected a mapping, got 3"]


def test_a_file_with_many_problems_reports_all_of_them_in_line_order(tmp_path):
    content = with_lines({
        3: "bus: {protocol: 1.0, baudrate: 4500000}",
        7: "    axis: [0, 0]",
        9: "    limits: [150, -150]",
        10: "    max_velocity: 300",
        11: "    servo: {id: 300, model: XM430-W999, offset: 0, direction: 2}",
        12: "  - name: yaw",
        13: "    group: hip",
        14: "    axis: [0, 0, 0]",
        15: "    origin: [0, 0, x]",
        16: "    limits: [-190, 190]",
        17: "    max_velocty: 180",
        18: "    servo: {id: 1, model: XL330-M288}",
        19: "  - {name: c, group: elbow, axis: [0, 1, 0], origin: [0, 0, 0], limits: [-10, 10],\n"
            "     max_velocity: 100, servo: {id: 1, model: XM430-W350}}\n"
            "  - {name: d, group: shoulder, axis: [0, 1, 0], origin: [0, 0, 0], limits: [-10, 10],\n"
            "     max_velocity: 100, servo: {id: 4, model: XM430-W350}}\n"
            "tol: [0, 0, 0.2]",
    })
    assert problems_of(tmp_path, content) == [
        "1: tool: required key is missing",
        "3: bus.protocol: expected one of 2.0, got 1.0",
        "3: bus.baudrate: expected one of 9600, 57600, 115200, 1000000, 2000000, 3000000, 4000000, got 4500000",
        "7: joints[0].axis: expected 3 numbers, got 2",
        "9: joints[0].limits: expected lower < upper, got [150 deg, -150 deg]",
        "11: joints[0].servo.id: expected an id in 0..252, got 300",
        f"11: joints[0].servo.model: expected a servo model: one of {MODELS}, got 'XM430-W999'",
        "11: joints[0].servo.direction: expected 1 or -1, got 2",
        "12: joints[1].max_velocity: required key is missing",
        "12: joints[1].name: duplicate joint name 'yaw' (also joints[0])",
        "13: joints[1].group: expected one of shoulder, elbow, wrist, got 'hip'",
        "14: joints[1].axis: expected a non-zero axis, got [0, 0, 0]",
        "15: joints[1].origin[2]: expected a finite number, got 'x'",
        "16: joints[1].limits: expected limits the servo can reach (ticks 0..4095), got [-190 deg, 190 deg]"
        " -> ticks -114..4210 with offset 0 deg, direction 1",
        f"17: joints[1].max_velocty: unknown key; did you mean 'max_velocity'? expected one of {JOINT_KEYS}",
        "20: joints[2].servo.id: duplicate servo id 1 (also joints[1])",
        "21: joints[3].group: expected the joints of group 'shoulder' to be contiguous in the chain, "
        "but joints[2] (c) is in group 'elbow'",
        "23: tol: unknown key; did you mean 'tool'? expected one of name, description, units, bus, "
        "torque_off_on_exit, joints, tool, link_radius, clearance, obstacles, poses",
    ]


@pytest.mark.parametrize(("content", "expected"), [
    ("name: t\njoints: [0, 0, 1\ntool: 1\n",
     "3: YAML syntax error: expected ',' or ']', but got ':' (while parsing a flow sequence started at line 2)"),
    ("name: t\n  units: deg\n", "2: YAML syntax error: mapping values are not allowed here"),
    ("name: *nope\n", "1: YAML syntax error: found undefined alias 'nope'"),
    ("- name: t\n", "1: expected a mapping, got a list of 1"),
])
def test_yaml_syntax_and_shape_errors_are_one_problem_with_its_line(tmp_path, content, expected):
    assert problems_of(tmp_path, content) == [expected]


def test_empty_and_missing_files(tmp_path):
    empty = tmp_path / "empty.yaml"
    empty.write_text("# nothing here\n")
    with pytest.raises(ConfigError, match=rf"^{re.escape(str(empty))}: the file is empty$"):
        load_arm(empty)
    missing = tmp_path / "missing.yaml"
    with pytest.raises(ConfigError, match=rf"^{re.escape(str(missing))}: cannot read the file: No such file"):
        load_arm(missing)


def test_problems_carry_file_line_and_field(tmp_path):
    path = tmp_path / "arm.yaml"
    path.write_text(with_line(14, "    axis: [0, 0, 0]"))
    with pytest.raises(ConfigError) as caught:
        load_arm(path)
    (problem,) = caught.value.problems
    assert (problem.file, problem.line, problem.field) == (str(path), 14, "joints[1].axis")


# -- find_arm --------------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(PRESET_EXPECTED))
def test_find_arm_resolves_preset_names_from_any_directory(tmp_path, monkeypatch, name):
    monkeypatch.chdir(tmp_path)
    path = find_arm(name)
    assert path.resolve() == (PRESETS / f"{name}.yaml").resolve()
    assert load_arm(path).name == name


def test_find_arm_takes_paths_as_they_are(tmp_path, monkeypatch):
    shutil.copy(PRESETS / "armctl-6.yaml", tmp_path / "mine.yaml")
    (tmp_path / "sub").mkdir()
    shutil.copy(PRESETS / "armctl-4.yaml", tmp_path / "sub" / "armctl-6")  # a file named like a preset
    monkeypatch.chdir(tmp_path)
    assert find_arm("mine.yaml") == Path("mine.yaml")
    assert load_arm(find_arm("mine.yaml")).name == "armctl-6"
    assert find_arm(tmp_path / "mine.yaml") == tmp_path / "mine.yaml"
    assert find_arm("sub/armctl-6") == Path("sub/armctl-6")  # a folder in it: a path, not the preset
    assert load_arm(find_arm("sub/armctl-6")).name == "armctl-4"
    assert find_arm("elsewhere.yaml") == Path("elsewhere.yaml")  # load_arm reports it missing


def test_find_arm_takes_a_bare_name_that_is_no_preset_but_a_file(tmp_path, monkeypatch):
    shutil.copy(PRESETS / "armctl-4.yaml", tmp_path / "bench-arm")
    monkeypatch.chdir(tmp_path)
    assert find_arm("bench-arm") == Path("bench-arm")


def test_find_arm_unknown_name_lists_the_presets():
    with pytest.raises(ConfigError, match=r"^armctl-9: no such arm file or preset; "
                                          r"presets: armctl-4, armctl-6, openmanipulator-x$"):
        find_arm("armctl-9")


# -- the types on their own -----------------------------------------------------------


def servo(**kw) -> ServoSpec:
    return ServoSpec(**{"id": 1, "model": "XM430-W350", **kw})


def joint(**kw) -> JointSpec:
    args = {"name": "j", "group": "elbow", "axis": [0, 0, 2], "origin": [0, 0, 0], "limits": (-1, 1),
            "max_velocity": 1.0, "servo": servo()}
    return JointSpec(**{**args, **kw})


def test_types_check_their_values_on_construction():
    assert tuple(joint().axis) == (0, 0, 1)
    assert not joint().axis.flags.writeable
    with pytest.raises(ValueError, match=r"^servo 253 id: expected an id in 0\.\.252, got 253$"):
        servo(id=253)
    with pytest.raises(ValueError, match=r"^servo 1 direction: expected 1 or -1, got 0$"):
        servo(direction=0)
    with pytest.raises(ValueError, match=r"^servo 1 model: expected a servo model: one of XL330"):
        servo(model="AX-12")
    with pytest.raises(ValueError, match=r"^joint j axis: expected a non-zero axis, got \[0, 0, 0\]$"):
        joint(axis=[0, 0, 0])
    with pytest.raises(ValueError, match=r"^joint j group: expected one of shoulder, elbow, wrist, got 'hip'$"):
        joint(group="hip")
    with pytest.raises(ValueError, match=r"^joint j limits: expected lower < upper, got \[1 rad, -1 rad\]$"):
        joint(limits=(1, -1))
    with pytest.raises(ValueError, match=r"^joint j max_velocity: expected at most 4\.81711 rad/s"):
        joint(max_velocity=5.0)
    with pytest.raises(ValueError, match=r"^bus baudrate: expected one of 9600, "):
        BusSpec(baudrate=1234)


def test_arm_spec_checks_the_chain():
    a, b = joint(name="a", servo=servo(id=1)), joint(name="a", servo=servo(id=1))
    with pytest.raises(ValueError, match=r"^joints\[1\]\.name: duplicate joint name 'a' \(also joints\[0\]\)\n"
                                         r"joints\[1\]\.servo\.id: duplicate servo id 1 \(also joints\[0\]\)$"):
        ArmSpec("x", (a, b), tool=[0, 0, 0])
    with pytest.raises(ValueError, match=r"^joints: expected at least one joint$"):
        ArmSpec("x", (), tool=[0, 0, 0])
    arm = ArmSpec("x", (a,), tool=[0, 0, 0.1])
    assert arm.joint("a") is a
    with pytest.raises(KeyError, match="arm x has no joint 'b'; it has: a"):
        arm.joint("b")


# -- yamltree on its own (the waypoint parser reuses it) --------------------------------


def test_yamltree_mapping_reads_strictly_and_collects_problems():
    root = parse_yaml("a: x\nb: 1\nc: 2\n", "f.yaml")
    problems = Problems("f.yaml")
    top = Mapping.of(root, problems)
    assert top.required("a", text) == "x"
    assert top.optional("z", text, "default") == "default"
    top.required("b", text)
    top.finish()
    assert [str(p) for p in problems.found] == [
        "f.yaml:2: b: expected a non-empty text, got 1",
        "f.yaml:3: c: unknown key; expected one of a, z, b",
    ]
    with pytest.raises(ConfigError) as caught:
        problems.raise_if_any()
    assert len(caught.value.problems) == 2


# -- docs/arm-files.md: its examples run -----------------------------------------------


def _doc_blocks(language: str) -> list[str]:
    doc = (REPO / "docs" / "arm-files.md").read_text()
    return re.findall(rf"```{language}\n(.*?)```", doc, flags=re.DOTALL)


def test_docs_example_file_loads(tmp_path):
    (example,) = _doc_blocks("yaml")
    path = tmp_path / "example.yaml"
    path.write_text(example)
    arm = load_arm(path)
    assert arm.joint_names == ("shoulder_yaw",)
    assert arm.joints[0].max_acceleration == pytest.approx(math.radians(720))
    assert arm.pose_names == ("home", "rest") and arm.pose("rest") == {"shoulder_yaw": 0.0}


def test_docs_python_example_runs():
    (example,) = _doc_blocks("python")
    namespace: dict = {}
    exec(compile(example, "docs/arm-files.md", "exec"), namespace)  # noqa: S102 - our own docs
    assert namespace["arm"].name == "armctl-4"


_BASE_LINES = BASE.splitlines(keepends=True)
# BASE's first joint under an anchor, then two joints that merge it in.
ANCHORED = "".join(_BASE_LINES[:4]) + "  - &pitch\n    name: a\n" + "".join(_BASE_LINES[5:11]) + """\
  - <<: *pitch
    name: b
    servo: {id: 2, model: XM430-W350}
  - <<: [*pitch]
    name: c
    servo: {<<: {model: XM430-W350}, id: 3}
tool: [0, 0, 0]
"""


def test_yaml_anchors_and_merge_keys_fill_in_keys_not_given(tmp_path):
    path = tmp_path / "arm.yaml"
    path.write_text(ANCHORED)
    arm = load_arm(path)
    assert arm.joint_names == ("a", "b", "c")
    assert arm.servo_ids == (1, 2, 3)
    assert arm.joints[2].limits == arm.joints[0].limits


def test_a_problem_in_a_merged_value_points_at_the_line_that_holds_it(tmp_path):
    content = ANCHORED.replace("[-150, 150]", "[90, -90]").replace("  - <<: [*pitch]", "  - <<: 5")
    assert problems_of(tmp_path, content) == [
        "10: joints[0].limits: expected lower < upper, got [90 deg, -90 deg]",
        "10: joints[1].limits: expected lower < upper, got [90 deg, -90 deg]",
        "16: joints[2]: expected a mapping to merge (<<), got 5",
    ] + [f"16: joints[2].{key}: required key is missing"
         for key in ("group", "axis", "origin", "limits", "max_velocity")]


def test_specs_compare_and_hash_by_value():
    a, b = load_arm(find_arm("armctl-6")), load_arm(find_arm("armctl-6"))
    assert a == b and hash(a) == hash(b) and a is not b
    assert a.joints[0] == b.joints[0] and a.joints[0] != b.joints[1]
    assert len({a, b, load_arm(find_arm("armctl-4"))}) == 2
    assert ArmSpec(a.name, a.joints, tool=[0, 0, 0.1]) != a  # only the tool differs
