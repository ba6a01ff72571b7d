"""Rewriting servo values of an arm file: the values asked for change, every other byte stays."""

from __future__ import annotations

from pathlib import Path

import pytest

from armctl.config.arm_file import load_arm
from armctl.config.arm_rewrite import rewrite_servos
from armctl.errors import ConfigError

REPO = Path(__file__).resolve().parents[2]

BLOCK = """\
name: two   # a comment
units: deg
joints:
  - name: a
    group: shoulder
    axis: [0, 0, 1]
    origin: [0, 0, 0.05]
    limits: [-90, 90]
    max_velocity: 100
    servo:                  # block style, no offset
      id: 1
      model: XM430-W350     # the big one\r
  - name: b
    group: shoulder
    axis: [0, 1, 0]
    origin: [0, 0, 0.05]
    limits: [-90, 90]
    max_velocity: 100
    servo: {id: 2, model: XM430-W350}
tool: [0.1, 0, 0]
"""


def test_values_present_change_in_place_and_every_other_byte_stays():
    source = (REPO / "configs" / "arms" / "armctl-4.yaml").read_text()
    got = rewrite_servos(source, "armctl-4.yaml", {"shoulder_yaw": {"offset": "12.5"},
                                                   "elbow_pitch": {"offset": "-3", "direction": "-1"}})
    expected = source.replace("servo: {id: 1, model: XM430-W350, offset: 0, direction: 1}",
                              "servo: {id: 1, model: XM430-W350, offset: 12.5, direction: 1}")
    expected = expected.replace("servo: {id: 4, model: XM430-W350, offset: 0, direction: 1}",
                                "servo: {id: 4, model: XM430-W350, offset: -3, direction: -1}")
    assert got == expected != source


def test_missing_keys_are_added_to_block_and_flow_mappings(tmp_path):
    got = rewrite_servos(BLOCK, "two.yaml", {"a": {"offset": "7.25", "direction": "-1"}, "b": {"offset": "-1"}})
    expected = BLOCK.replace("      model: XM430-W350     # the big one\r\n",
                             "      model: XM430-W350     # the big one\r\n      offset: 7.25\r\n      direction: -1\r\n")
    expected = expected.replace("servo: {id: 2, model: XM430-W350}", "servo: {id: 2, model: XM430-W350, offset: -1}")
    assert got == expected
    path = tmp_path / "two.yaml"
    path.write_bytes(got.encode())
    spec = load_arm(path)
    assert [(j.servo.offset, j.servo.direction) for j in spec.joints] == [
        (pytest.approx(0.12653637), -1), (pytest.approx(-0.01745329), 1)]


def test_a_joint_the_file_lacks_or_a_shared_servo_mapping_is_refused():
    with pytest.raises(ConfigError, match="two.yaml: joints: no joint 'c' to rewrite"):
        rewrite_servos(BLOCK, "two.yaml", {"c": {"offset": "1"}})
    shared = BLOCK.replace("servo:                  # block style, no offset", "servo: &s").replace(
        "servo: {id: 2, model: XM430-W350}", "servo: *s")
    with pytest.raises(ConfigError, match="the servo mapping of b is shared with a"):
        rewrite_servos(shared, "two.yaml", {"a": {"offset": "1"}, "b": {"offset": "2"}})
