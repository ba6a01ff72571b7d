"""`armctl move / read / run --speed / --end-pose` in simulation, and the refusals of every new
option (exit 2, one line, nothing moved). One subprocess covers the command line of `move`; the rest
run in-process through `armctl.cli.main`; motions are short (about a second of simulated time)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from armctl.cli import main
from armctl.config import load_arm
from armctl.control.runlog import read_run_log
from tests.cli.test_cli import armctl

ARM4 = load_arm("armctl-4")
SHORT = """\
arm: armctl-4
units: deg
waypoints:
  - name: a
    shoulder: {euler: [20, 0, 0], seq: ZYX}
    elbow: {angle: -20}
  - name: b
    duration: 0.6
    shoulder: {euler: [0, 0, 0], seq: ZYX}
    elbow: {angle: -40}
"""


def in_process(capsys, *args: str) -> tuple[int, str, str]:
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def angles(pose: dict[str, float]) -> np.ndarray:
    return np.array([pose[name] for name in ARM4.joint_names])


def test_move_in_simulation_starts_at_home_and_ends_on_the_asked_angles(tmp_path):
    log = tmp_path / "move.csv"
    result = armctl("move", "shoulder_yaw=30", "elbow_pitch=-45", "--arm", "armctl-4", "--log", str(log))
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("move shoulder_yaw=30 elbow_pitch=-45 on armctl-4 (simulation):")
    assert "torque: held" in result.stdout
    run = read_run_log(log)
    np.testing.assert_allclose(run.command[0], 0.0, atol=1e-9)  # home: every joint at 0
    np.testing.assert_allclose(run.command[-1], np.radians([30, 0, 0, -45]), atol=1e-9)  # exact, others kept


def test_move_to_a_pose_with_release_ends_there_with_torque_off(tmp_path, capsys):
    log, mcap = tmp_path / "rest.csv", tmp_path / "rest.mcap"  # run's recording options are move's too
    code, out, err = in_process(capsys, "move", "--pose", "rest", "--arm", "armctl-4", "--release",
                                "--duration", "1.5", "--log", str(log), "--log", str(mcap))
    assert code == 0, err
    assert "torque: off" in out
    assert f"wrote {mcap} (" in out and mcap.stat().st_size > 0
    run = read_run_log(log)
    np.testing.assert_allclose(run.command[-1], angles(ARM4.pose("rest")), atol=1e-9)
    assert run.t[-1] == pytest.approx(1.5)


def test_run_end_pose_and_speed(tmp_path, capsys):
    waypoints = tmp_path / "short.yaml"
    waypoints.write_text(SHORT)
    logs = {speed: tmp_path / f"run-{speed}.csv" for speed in ("1", "0.5")}
    outs = {}
    for speed, log in logs.items():
        code, outs[speed], err = in_process(capsys, "run", str(waypoints), "--speed", speed, "--end-pose", "home",
                                            "--log", str(log))
        assert code == 0, err
    fast, slow = read_run_log(logs["1"]), read_run_log(logs["0.5"])
    assert slow.t[-1] == pytest.approx(2 * fast.t[-1], abs=2e-6)  # every segment twice as long (log: 1 us)
    for run in (fast, slow):
        np.testing.assert_allclose(run.command[-1], 0.0, atol=1e-9)  # then home, the end pose
    # the simulation starts at home, not at waypoint a: run says it adds a move there, and how long
    lead = [line for line in outs["1"].splitlines() if line.startswith("the arm is not at")]
    assert lead and lead[0].startswith('the arm is not at waypoints[0] "a": a ')
    seconds = float(lead[0].split(": a ")[1].split(" s move")[0])
    slow_lead = next(line for line in outs["0.5"].splitlines() if line.startswith("the arm is not at"))
    assert float(slow_lead.split(": a ")[1].split(" s move")[0]) == pytest.approx(2 * seconds, abs=0.011)
    total = float(lead[0].split("(")[1].split(" s in all")[0])
    assert total == pytest.approx(fast.t[-1], abs=0.005)


def test_read_in_simulation_reads_the_home_pose_of_the_arm_file(tmp_path, capsys):
    arm = tmp_path / "arm.yaml"
    arm.write_text(ARM4.source.read_text().replace("home: {shoulder_yaw: 0,", "home: {shoulder_yaw: 12.5,"))
    code, out, err = in_process(capsys, "read", "--arm", str(arm), "--json")
    assert code == 0, err
    assert "simulation of armctl-4 at its home pose" in err
    sample = json.loads(out)
    assert sample["joints"]["shoulder_yaw"]["position"] == math.radians(12.5)
    assert [sample["joints"][name]["position"] for name in ARM4.joint_names[1:]] == [0.0, 0.0, 0.0]
    code, out, _ = in_process(capsys, "read", "--arm", str(arm), "--units", "rad")
    assert code == 0
    assert out.splitlines()[0].split()[:3] == ["joint", "angle", "[rad]"]
    assert out.splitlines()[1].split()[:2] == ["shoulder_yaw", f"{math.radians(12.5):.2f}"]


@pytest.mark.parametrize("args, message", [
    (["move", "elbow=10"], "elbow=10: expected JOINT=ANGLE with JOINT one of shoulder_yaw, shoulder_pitch, "
                           "shoulder_roll, elbow_pitch"),
    (["move", "elbow_pitch=170"], "elbow_pitch=170: expected an angle within the limits [-145 deg, 145 deg], "
                                  "got 170 deg"),
    (["move", "elbow_pitch=up"], "elbow_pitch=up: expected JOINT=ANGLE with ANGLE a number of deg"),
    (["move", "--pose", "sleep"], "--pose sleep: arm armctl-4 has no pose 'sleep'; it has: home, rest"),
    (["move"], "give JOINT=ANGLE ... or --pose NAME (one of the two)"),
    (["move", "--pose", "rest", "--duration", "0"], "--duration 0: expected a positive number of seconds"),
    (["move", "--pose", "rest", "--speed", "0"], "--speed 0: expected a fraction 0 < F <= 1"),
    (["move", "shoulder_pitch=100"], 'waypoints[0] "move": this pose collides'),
    (["read", "--watch"], "--watch needs --port"),
])
def test_bad_input_to_move_and_read_is_refused_with_exit_2(capsys, args, message):
    code, out, err = in_process(capsys, *args, "--arm", "armctl-4")
    assert code == 2, (out, err)
    assert message in err and "Traceback" not in err
    assert "completed" not in out


@pytest.mark.parametrize("args, message", [
    (["--speed", "0"], "--speed 0: expected a fraction 0 < F <= 1"),
    (["--speed", "1.5"], "--speed 1.5: expected a fraction 0 < F <= 1"),
    (["--end-pose", "sleep"], "--end-pose sleep: arm armctl-4 has no pose 'sleep'; it has: home, rest"),
])
def test_bad_speed_and_end_pose_are_refused_with_exit_2(capsys, args, message):
    code, out, err = in_process(capsys, "run", "wave", *args)
    assert code == 2 and message in err, err
    assert out == ""
