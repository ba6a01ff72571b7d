"""The views of a run: the MCAP log (read back with mcap's reader and the ROS 2 decoder), the
Rerun recording (read back with Rerun's RrdReader), the video (decoded with PyAV) and `armctl plot`,
all of one short simulated run made once for the module."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from armctl.config import load_arm
from armctl.config.waypoints import load_waypoints
from armctl.control.loop import SafetyLimits, run
from armctl.control.runlog import RunLog, read_run_log
from armctl.errors import HardwareError
from armctl.hardware.mujoco.backend import MujocoBackend
from armctl.kinematics.arm import Arm
from armctl.planning.planner import plan
from armctl.scene.actuators import servo_dynamics
from armctl.scene.model import mujoco_fk
from armctl.views.mcap_log import McapLog, read_mcap_log
from armctl.views.rerun_recording import RerunRecording
from armctl.views.video import StateRecorder, frame_times

REPO = Path(__file__).resolve().parents[2]
RATE = 100.0


@pytest.fixture(scope="module")
def recorded(short_file):
    """One 0.8 s simulated run fed to every sink: (folder, plan, summary, recorder)."""
    folder = short_file.parent
    spec = load_arm("armctl-4")
    arm = Arm.from_config(spec)
    planned = plan(load_waypoints(short_file), arm)
    recorder = StateRecorder(folder / "run.mp4")
    sinks = [RunLog(folder / "run.csv"), McapLog(folder / "run.mcap", spec, "test"),
             RerunRecording(spec, save=folder / "run.rrd"), recorder]
    summary = run(planned, arm, MujocoBackend(spec), rate=RATE, sinks=sinks)
    return folder, planned, summary, recorder


def test_every_sink_saw_every_cycle(recorded):
    _, _, summary, recorder = recorded
    assert summary.stopped == "completed" and summary.cycles == summary.planned_cycles == 81
    assert recorder.cycles == len(recorder.angles) == summary.cycles


def test_the_mcap_log_holds_the_csv_run_as_ros2_messages(recorded):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    folder, planned, summary, _ = recorded
    csv = read_run_log(folder / "run.csv")
    messages: dict[str, list] = {}
    with (folder / "run.mcap").open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        schemas = {channel.topic: reader.get_summary().schemas[channel.schema_id].name
                   for channel in reader.get_summary().channels.values()}
        for _, channel, mcap_message, message in reader.iter_decoded_messages():
            messages.setdefault(channel.topic, []).append((mcap_message.log_time, message))
        attachments = list(reader.iter_attachments())
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert schemas == {"/plan": "trajectory_msgs/msg/JointTrajectory", "/joint_commands": "sensor_msgs/msg/JointState",
                       "/joint_states": "sensor_msgs/msg/JointState",
                       "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray", "/summary": "std_msgs/msg/String"}
    states = [m for _, m in messages["/joint_states"]]
    commands = [m for _, m in messages["/joint_commands"]]
    assert len(states) == len(commands) == summary.cycles == len(csv.t)
    assert all(tuple(m.name) == csv.joint_names for m in states + commands)
    np.testing.assert_allclose([m.position for m in states], csv.measured, rtol=0, atol=1e-12)
    np.testing.assert_allclose([m.position for m in commands], csv.command, rtol=0, atol=1e-12)
    # effort is a torque [N m]: within each servo's stall torque, never a current in amperes
    stall = [servo_dynamics(j.servo.model).force_limit for j in load_arm("armctl-4").joints]
    efforts = np.array([m.effort for m in states])
    assert np.all(np.abs(efforts) <= np.array(stall) + 1e-9) and np.abs(efforts).max() > 0
    # stamped with UNIX time: the run's start plus its clock; log time = header stamp
    start = float(metadata["armctl"]["wall_start"])
    stamps = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in states])
    np.testing.assert_allclose(stamps - start, np.arange(1, summary.cycles + 1) / RATE, atol=1e-6)
    assert [t for t, _ in messages["/joint_states"]] == [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
                                                          for m in states]
    (_, trajectory), = messages["/plan"]
    assert len(trajectory.points) == summary.planned_cycles and tuple(trajectory.joint_names) == csv.joint_names
    np.testing.assert_allclose(trajectory.points[-1].positions, planned.keyframes[-1].angles, atol=1e-9)
    assert 1 <= len(messages["/diagnostics"]) <= summary.cycles
    status = messages["/diagnostics"][0][1].status
    assert [s.name for s in status] == list(csv.joint_names)
    assert {v.key for v in status[0].values} >= {"effort [N m]", "velocity [rad/s]"}
    (_, text), = messages["/summary"]
    assert yaml.safe_load(text.data)["stopped"] == "completed" and yaml.safe_load(text.data)["cycles"] == 81
    assert [a.name for a in attachments] == ["armctl-4.yaml"]
    assert attachments[0].data == (REPO / "configs" / "arms" / "armctl-4.yaml").read_bytes()
    assert metadata["armctl"]["arm"] == "armctl-4" and metadata["armctl"]["rate_hz"] == "100.0"
    assert metadata["armctl"]["backend"] == "simulation of armctl-4" and metadata["armctl"]["armctl_version"] == "test"
    back = read_mcap_log(folder / "run.mcap")
    assert back.run.joint_names == csv.joint_names and [w for w, _ in back.waypoints] == ["home", "raised"]
    np.testing.assert_array_equal(back.run.measured, csv.measured)


def test_the_rerun_recording_has_every_joint_and_link_once_a_cycle(recorded):
    import rerun as rr

    folder, _, summary, _ = recorded
    rows: dict[str, int] = {}
    static: set[str] = set()
    for chunk in rr.chunk.RrdReader(folder / "run.rrd").stream():
        if chunk.is_static:
            static.add(chunk.entity_path)
        else:
            rows[chunk.entity_path] = rows.get(chunk.entity_path, 0) + chunk.num_rows
    spec = load_arm("armctl-4")
    for joint in spec.joint_names:
        for series in ("command", "measured", "error"):
            assert rows[f"/joints/{joint}/{series}"] == summary.cycles
        assert rows[f"/arm/{joint}_link"] == summary.cycles
        assert f"/arm/{joint}_link/{joint}_bracket" in static  # its capsule, from the generated model
    assert rows["/arm/tool"] == summary.cycles
    assert {"/arm/world/base_servo", "/arm/shoulder_yaw_link/shoulder_yaw_servo", "/plan/tool_path",
            "/plan/waypoints"} <= static
    assert rows["/events"] == 1 and rows["/arm/tool_path"] == 1


def recorded_column(path: Path, entity: str, column: str) -> np.ndarray:
    """The values of `column` of `entity` in the .rrd `path`, ordered by the `cycle` timeline."""
    import rerun as rr

    cycles, values = [], []
    for chunk in rr.chunk.RrdReader(path).stream():
        if chunk.entity_path == entity:
            batch = chunk.to_record_batch()
            cycles += batch.column("cycle").to_pylist()
            values += [row[0] for row in batch.column(column).to_pylist()]
    return np.array(values)[np.argsort(cycles, kind="stable")]


def test_the_rerun_recording_holds_the_measured_angles_and_places_the_tool_by_mujoco_s_kinematics(recorded):
    folder, _, _, _ = recorded
    csv = read_run_log(folder / "run.csv")
    for j, joint in enumerate(csv.joint_names):
        np.testing.assert_array_equal(recorded_column(folder / "run.rrd", f"/joints/{joint}/measured",
                                                      "Scalars:scalars"), csv.measured[:, j])
    tool = recorded_column(folder / "run.rrd", "/arm/tool", "Points3D:positions")
    reference = mujoco_fk(load_arm("armctl-4"), csv.measured).positions[:, -1]
    np.testing.assert_allclose(tool, reference, atol=1e-6)  # Rerun keeps positions in float32


VIDEO_SCRIPT = """
import sys
import numpy as np
from armctl.config import load_arm
from armctl.views.video import render_video
saved = np.load(sys.argv[1])
print(render_video(load_arm("armctl-4"), saved["clock"], saved["angles"], sys.argv[2], fps=30, size=(96, 64)))
"""


def test_the_video_has_a_frame_every_thirtieth_of_a_second_and_shows_the_motion(recorded):
    import av

    folder, _, _, recorder = recorded
    np.savez(folder / "states.npz", clock=recorder.clock, angles=recorder.angles)
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    done = subprocess.run([sys.executable, "-c", VIDEO_SCRIPT, str(folder / "states.npz"), str(folder / "run.mp4")],
                          env=env, capture_output=True, text=True, timeout=300)
    if done.returncode and "offscreen rendering" in done.stderr:
        pytest.skip(f"no offscreen OpenGL here: {done.stderr.strip().splitlines()[-1]}")
    assert done.returncode == 0, done.stderr
    duration = recorder.clock[-1] - recorder.clock[0]
    with av.open(str(folder / "run.mp4")) as container:
        frames = [frame.to_ndarray(format="rgb24").astype(int) for frame in container.decode(video=0)]
    assert int(done.stdout) == len(frames) == len(frame_times(duration, 30))
    assert abs(len(frames) - duration * 30) <= 1
    assert frames[0].shape == (64, 96, 3)
    def moved(a, b) -> int:  # pixels that changed colour (the arm is orange over a grey floor)
        return int((np.abs(a - b).max(axis=-1) > 40).sum())

    assert moved(frames[0], frames[-1]) > 20  # the arm is in a different pose at the end
    assert moved(frames[0], frames[1]) < moved(frames[0], frames[-1])


def test_plot_draws_both_logs(recorded):
    from armctl.views.plot import plot_log

    folder, _, summary, _ = recorded
    for log in ("run.csv", "run.mcap"):
        out = folder / f"{log}.png"
        assert plot_log(folder / log, out) == summary.cycles
        assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 10_000


def test_a_fault_ends_every_log_complete_with_the_fault_in_it(short_file):
    """The elbow blocked at 5° (it is to reach -20°) ends the run with a tracking fault (beyond 5° for 0.1 s); each sink is closed with the
    partial summary: the MCAP /summary says fault, the Rerun events hold it as an error."""
    import rerun as rr
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    folder = short_file.parent / "fault"
    folder.mkdir()
    spec = load_arm("armctl-4")
    arm = Arm.from_config(spec)
    planned = plan(load_waypoints(short_file), arm)
    backend = MujocoBackend(spec)
    sinks = [RunLog(folder / "f.csv"), McapLog(folder / "f.mcap", spec, "test"),
             RerunRecording(spec, save=folder / "f.rrd")]
    backend.connect()
    backend.block_joint("elbow_pitch", -0.087, 0.087)
    with pytest.raises(HardwareError, match="tracking fault on joint elbow_pitch") as caught:
        run(planned, arm, backend, rate=RATE, sinks=sinks,
            limits=SafetyLimits(tracking_error=math.radians(5), tracking_time=0.1))
    summary = caught.value.summary
    assert summary.stopped == "fault" and 0 < summary.cycles < summary.planned_cycles
    assert [sink.cycles for sink in sinks] == [summary.cycles] * 3
    assert len(read_run_log(folder / "f.csv").t) == summary.cycles
    with (folder / "f.mcap").open("rb") as f:
        (_, _, _, text), = make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
            topics=["/summary"])
    assert yaml.safe_load(text.data)["stopped"] == "fault"
    events = [chunk.to_record_batch() for chunk in rr.chunk.RrdReader(folder / "f.rrd").stream()
              if chunk.entity_path == "/events"]
    assert [batch.column("TextLog:level").to_pylist() for batch in events] == [[["ERROR"]]]
    assert "tracking fault on joint elbow_pitch" in events[0].column("TextLog:text").to_pylist()[0][0]
