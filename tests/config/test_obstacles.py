"""`obstacles:` and `clearance:` in waypoint and arm files: shapes read in metres and the
file's angle units, every mistake named with file, line and field."""

from __future__ import annotations

import math

import numpy as np
import pytest

from armctl.config.arm_file import load_arm
from armctl.config.waypoints import load_waypoints
from armctl.errors import ConfigError

HEAD = "arm: armctl-4\nunits: deg\nwaypoints:\n  - shoulder: {quat: [1, 0, 0, 0]}\n"


def written(tmp_path, text: str, name: str = "w.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def problems(load, path) -> list[str]:
    with pytest.raises(ConfigError) as info:
        load(path)
    return [str(p).replace(str(path.parent) + "/", "") for p in info.value.problems]


def test_every_shape_is_read_in_metres_and_the_files_units(tmp_path):
    job = load_waypoints(written(tmp_path, HEAD + """\
clearance: 0.008
obstacles:
  - name: coffee_mug
    cylinder: {center: [0.2, 0.1, 0.05], radius: 0.04, height: 0.1}
  - sphere: {center: [0, 0.3, 0.2], radius: 0.05}
  - name: book
    box: {center: [0.25, -0.1, 0.02], size: [0.2, 0.15, 0.04], orientation: {euler: [30, 0, 0], seq: ZYX}}
"""))
    assert job.clearance == 0.008
    mug, ball, book = job.obstacles
    assert (mug.name, mug.shape, mug.center, mug.size, mug.line) == ("coffee_mug", "cylinder", (0.2, 0.1, 0.05),
                                                                      (0.04, 0.1), 7)
    assert (ball.name, ball.shape, ball.size) == ("obstacle 1", "sphere", (0.05,))
    assert book.size == (0.2, 0.15, 0.04)
    np.testing.assert_allclose(book.orientation, [math.cos(math.radians(15)), 0, 0, math.sin(math.radians(15))])


def test_a_file_without_obstacles_has_none_and_no_clearance(tmp_path):
    job = load_waypoints(written(tmp_path, HEAD))
    assert job.obstacles == () and job.clearance is None
    spec = load_arm("armctl-4")
    assert spec.obstacles == () and spec.clearance is None and spec.link_radius == 0.012


def test_an_arm_file_declares_obstacles_clearance_and_link_radius(tmp_path):
    text = load_arm("armctl-4").source.read_text() + """\
link_radius: 0.015
clearance: 0.01
obstacles:
  - name: wall
    box: {center: [0, -0.3, 0.2], size: [1, 0.02, 0.4], orientation: {rotvec: [0, 0, 0]}}
"""
    spec = load_arm(written(tmp_path, text, "arm.yaml"))
    assert (spec.link_radius, spec.clearance, [o.name for o in spec.obstacles]) == (0.015, 0.01, ["wall"])
    assert spec == load_arm(written(tmp_path, text, "arm.yaml"))  # value equality still holds


@pytest.mark.parametrize("text, expected", [
    ("clearance: -0.001\n", ["w.yaml:5: clearance: expected a distance ≥ 0 [m], got -0.001"]),
    ("obstacles:\n  - {sphere: {center: [0, 0, 0], radius: 0.1}, box: {center: [0, 0, 0], size: [1, 1, 1]}}\n",
     ["w.yaml:6: obstacles[0]: expected exactly one shape of sphere, box, cylinder; got sphere, box"]),
    ("obstacles:\n  - {name: x}\n", ["w.yaml:6: obstacles[0]: expected exactly one shape of sphere, box, "
                                    "cylinder; got none"]),
    ("obstacles:\n  - sphere: {center: [0, 0], radius: -1}\n",
     ["w.yaml:6: obstacles[0].sphere.center: expected 3 numbers, got 2",
      "w.yaml:6: obstacles[0].sphere.radius: expected a length > 0 [m], got -1"]),
    ("obstacles:\n  - cylinder: {center: [0, 0, 0], radius: 0.1, hight: 2}\n",
     ["w.yaml:6: obstacles[0].cylinder.height: required key is missing",
      "w.yaml:6: obstacles[0].cylinder.hight: unknown key; did you mean 'height'? expected one of center, "
      "radius, height"]),
    ("obstacles:\n  - box: {center: [0, 0, 0], size: [1, 0, 1], orientation: {quat: [0, 0, 0, 0]}}\n",
     ["w.yaml:6: obstacles[0].box.size: expected 3 edge lengths > 0 [m], got [1, 0, 1]",
      "w.yaml:6: obstacles[0].box.orientation.quat: expected a non-zero quaternion (w, x, y, z), got [0, 0, 0, 0]"]),
    ("obstacles:\n  - {name: mug, sphere: {center: [0, 0, 0], radius: 1}}\n"
     "  - {name: mug, sphere: {center: [0, 0, 0], radius: 1}}\n  - {name: table, sphere: {center: [0, 0, 0], "
     "radius: 1}}\n",
     ["w.yaml:7: obstacles[1].name: duplicate obstacle name 'mug' (also line 6)",
      "w.yaml:8: obstacles[2].name: duplicate obstacle name 'table' (also the table)"]),
    ("obstacles: {sphere: 1}\n", ["w.yaml:5: obstacles: expected a list of obstacles, got a mapping"]),
])
def test_bad_obstacles_are_named_with_file_line_and_field(tmp_path, text, expected):
    assert problems(load_waypoints, written(tmp_path, HEAD + text)) == expected
