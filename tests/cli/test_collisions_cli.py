"""Collisions refused on the command line: exit 2, `file:line: ...` naming the waypoint or
segment, the time, the two parts and the distance; no traceback, nothing run."""

from __future__ import annotations

from conftest import armctl_here as armctl

TABLE = """\
arm: armctl-4
units: deg
waypoints:
  - shoulder: {quat: [1, 0, 0, 0]}
    elbow: {angle: 0}
  - duration: 2
    elbow: {angle: 145}
    easing: linear
"""
MUG = """\
arm: armctl-4
units: deg
obstacles:
  - name: coffee_mug
    sphere: {center: [0.26, 0, 0.156], radius: 0.02}   # 4 mm above the forearm
waypoints:
  - shoulder: {quat: [1, 0, 0, 0]}
    elbow: {angle: 0}
  - elbow: {angle: 20}
"""


def test_plan_check_and_run_refuse_a_segment_into_the_table(tmp_path):
    path = tmp_path / "table.yaml"
    path.write_text(TABLE)
    # the straight arm's forearm cap: 0.16 sin(e) > 0.103 m once the elbow passes 40.07°, at
    # t = 2 s * 40.07 / 145 = 0.553 s; the first check sample there is 0.555 s: e = 40.24°, 4.6 mm
    line = (f'{path}:6: segment waypoints[0] "#0" → waypoints[1] "#1": at t = 0.56 s forearm and table come '
            'within 4.6 mm, inside the clearance 5.0 mm; add a waypoint that steers around it')
    for command in (("plan", str(path)), ("check", str(path)), ("run", str(path), "--sim")):
        result = armctl(*command)
        assert result.returncode == 2, (command, result.stderr)
        assert line in result.stderr.splitlines(), result.stderr
        assert "Traceback" not in result.stderr and "completed" not in result.stdout


def test_a_declared_obstacle_is_named_and_clearance_decides(tmp_path):
    path = tmp_path / "mug.yaml"
    path.write_text(MUG)
    result = armctl("plan", str(path))
    assert result.returncode == 2
    assert result.stderr.strip() == (f'{path}:7: waypoints[0] "#0": this pose collides: forearm and coffee_mug '
                                     'come within 4.0 mm, inside the clearance 5.0 mm')
    path.write_text(MUG.replace("obstacles:", "clearance: 0.003\nobstacles:"))
    assert armctl("check", str(path)).returncode == 0
