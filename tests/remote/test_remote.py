"""`armctl serve` and its clients over real Zenoh sessions on localhost, with explicit TCP endpoints
on free ports (no multicast; 7447 only in the one zero-configuration test, behind a lock).

Two simulated arms are served for the whole module (`left` listens, `right` connects to it and
listens elsewhere, as a second `serve` of one machine does), each a process of its own; the
clients run in this process (`conftest.armctl_here`, `RemoteArm`) or, where they must be killed or
run alongside, as subprocesses. Nothing waits on a clock: every wait is for an event or a state,
with a generous bound.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import queue
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from armctl.config import find_arm, load_arm
from armctl.remote import names
from armctl.remote.client import RemoteArm, served_arms
from armctl.remote.session import (DEFAULT_ENDPOINT, Endpoints, client_session, free_port, port_free,
                                   serve_endpoints, zenoh_config)
from conftest import VIEWS_MOTION, ZERO_CONFIG_LOCK, Served, armctl_here

REPO = Path(__file__).resolve().parents[2]
ARM4 = load_arm(find_arm("armctl-4"))
END_TIMEOUT = 120.0  # [s] for a run's end
LONG = "wave"  # the 11 s demo: a run that is surely still moving when it is stopped or its client killed
WAVE = REPO / "configs" / "waypoints" / "wave.yaml"


def endpoint(port: int) -> str:
    return f"tcp/127.0.0.1:{port}"


@pytest.fixture(scope="module")
def hub():
    """The module's two served simulations: `left` listens on a free port, `right` connects to it."""
    first, second = free_port(), free_port()
    left = Served("--name", "left", "--arm", "armctl-4", "--sim", "--listen", endpoint(first))
    right = Served("--name", "right", "--arm", "armctl-4", "--sim", "--connect", endpoint(first), "--listen", endpoint(second))
    yield Endpoints((endpoint(first),))
    for served in (right, left):
        code, out, err = served.end()
        assert code == 0 and "Traceback" not in err, (out, err)


@pytest.fixture(scope="module")
def short(tmp_path_factory):
    path = tmp_path_factory.mktemp("remote") / "short.yaml"
    path.write_text(VIEWS_MOTION)
    return path


def connect(hub) -> list[str]:
    return ["--connect", *hub.connect]


def wait_for(condition, what: str, bound: float = END_TIMEOUT, every: float = 0.05):
    """condition()'s first true value, polled; AssertionError naming `what` after `bound` s (not a timing test)."""
    deadline = time.monotonic() + bound
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(every)
    raise AssertionError(f"never {what}")


class Events:
    """The JSON events of a served arm, as they arrive."""

    def __init__(self, hub, name: str):
        self.session = client_session(hub)
        self.arrived: queue.Queue = queue.Queue()
        self.subscriber = self.session.declare_subscriber(
            names.key(name, names.EVENTS), lambda sample: self.arrived.put(json.loads(sample.payload.to_string())))

    def next(self, kind: str, bound: float = END_TIMEOUT) -> dict:
        deadline = time.monotonic() + bound
        while True:
            event = self.arrived.get(timeout=max(0.0, deadline - time.monotonic()))
            if event["event"] == kind:
                return event

    def close(self) -> None:
        self.subscriber.undeclare()
        self.session.close()


def client(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "armctl", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, cwd=REPO, stdin=subprocess.DEVNULL)


# -- names and the zero-configuration rule (no session) -----------------------------------------

@pytest.mark.parametrize("name", ["left-arm", "9lives", "a/b", "", "arm.1"])
def test_serve_refuses_a_name_that_is_no_ros_name_component(name):
    done = armctl_here("serve", "--arm", "armctl-4", "--sim", "--name", name, "--listen", endpoint(free_port()))
    assert done.returncode == 2, done.stderr
    assert done.stderr.startswith(f"--name {name!r}: expected a ROS 2 name component (letters, digits and _"), \
        done.stderr
    assert "Traceback" not in done.stderr


def test_zero_configuration_listens_on_the_default_port_when_free_else_connects_to_it():
    with contextlib.closing(__import__("socket").socket()) as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        busy = taken.getsockname()[1]
        chosen = serve_endpoints(Endpoints(), default_port=busy)
        assert chosen.connect == (endpoint(busy),)
        (listen,) = chosen.listen
        assert listen.startswith("tcp/127.0.0.1:") and listen != endpoint(busy)
    idle = free_port()
    assert serve_endpoints(Endpoints(), default_port=idle) == Endpoints((), (endpoint(idle),))
    given = Endpoints(("tcp/10.0.0.2:7447",), ())
    assert serve_endpoints(given) == given  # given endpoints are taken as they are


def test_nothing_listens_beyond_localhost_and_multicast_scouting_is_off_unless_asked(tmp_path):
    config = zenoh_config("router", Endpoints((), ()))
    assert json.loads(config.get_json("listen/endpoints")) == []  # Zenoh's default: tcp/[::]:7447
    assert json.loads(config.get_json("scouting/multicast/enabled")) is False
    own = tmp_path / "zenoh.json5"
    own.write_text('{ listen: { endpoints: ["tcp/0.0.0.0:7450"] }, scouting: { multicast: { enabled: true } } }')
    config = zenoh_config("router", Endpoints(config=str(own)))
    assert json.loads(config.get_json("listen/endpoints")) == ["tcp/0.0.0.0:7450"]
    assert json.loads(config.get_json("scouting/multicast/enabled")) is True
    own.write_text('// no multicast here\n{ /* multicast: later */ listen: { endpoints: ["tcp/127.0.0.1:7450"] } }')
    config = zenoh_config("router", Endpoints(config=str(own)))  # only comments speak of it: still off
    assert json.loads(config.get_json("scouting/multicast/enabled")) is False


# -- two served simulations ---------------------------------------------------------------------

def test_a_raw_zenoh_subscriber_decodes_the_joint_states_with_rosbags(hub):
    """An independent ROS 2 library (rosbags' CDR) reads what `right`, holding its home pose, publishes."""
    from rosbags.typesys import Stores, get_typestore

    typestore = get_typestore(Stores.ROS2_HUMBLE)
    session = client_session(hub)
    arrived: queue.Queue = queue.Queue()
    subscriber = session.declare_subscriber("armctl/right/joint_states", lambda s: arrived.put(s.payload.to_bytes()))
    try:
        messages = [typestore.deserialize_cdr(arrived.get(timeout=30), "sensor_msgs/msg/JointState")
                    for _ in range(5)]
    finally:
        subscriber.undeclare()
        session.close()
    with RemoteArm("right", hub) as arm:
        state = arm.state()
    assert state["state"] == "idle" and state["joints"] == list(ARM4.joint_names)
    for message in messages:
        assert list(message.name) == list(ARM4.joint_names)
        assert message.header.stamp.sec > 1.7e9  # UNIX time
        np.testing.assert_allclose(message.position, state["position"], atol=1e-3)  # holding: still


def test_scan_sees_both_arms_through_one_endpoint(hub):
    done = armctl_here("scan", "--remote", *connect(hub))
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0].split() == ["name", "arm", "state", "joints", "backend"]
    assert [line.split()[:4] for line in lines[1:]] == [["left", "armctl-4", "idle", "4"],
                                                        ["right", "armctl-4", "idle", "4"]]
    assert served_arms(hub) == ["left", "right"]


def test_run_on_one_arm_while_reading_the_other(hub, short):
    local = armctl_here("run", str(short))
    running = client("run", LONG, "--remote", "left", *connect(hub))
    with RemoteArm("left", hub) as left:
        wait_for(lambda: left.state()["state"] == "running", "saw left running")
        done = armctl_here("read", "--remote", "right", "--json", *connect(hub))
        assert done.returncode == 0, done.stderr
        remote_fields = json.loads(done.stdout)
        here = json.loads(armctl_here("read", "--arm", "armctl-4", "--json").stdout)
        assert remote_fields.keys() == here.keys()
        assert remote_fields["joints"].keys() == here["joints"].keys()
        for joint, fields in remote_fields["joints"].items():
            assert fields.keys() == here["joints"][joint].keys(), joint
        table = armctl_here("read", "--remote", "right", *connect(hub))
        assert table.returncode == 0 and table.stdout.splitlines()[0].split()[:3] == ["joint", "angle", "[deg]"]
        assert left.state()["state"] == "running"  # the wave takes 11 s: still moving
        left.stop("the test")
    out, err = running.communicate(timeout=END_TIMEOUT)
    assert running.returncode == 1, (out, err)
    assert err.strip().splitlines()[-1] == "armctl: interrupted (stop requested by the test): motion stopped; torque off"
    assert out.splitlines()[0].startswith("the arm is not at waypoints[0]")  # the served arm stood elsewhere
    assert "interrupted: " in out and "torque: off" in out
    assert local.returncode == 0


def test_read_remote_watch_refreshes_until_ctrl_c(hub):
    watching = client("read", "--remote", "right", "--watch", "20", *connect(hub))
    try:
        tables = [watching.stdout.readline() for _ in range(12)]  # two tables of a header and 4 joints, a blank
        watching.send_signal(signal.SIGINT)
        out, err = watching.communicate(timeout=60)
    finally:
        watching.kill()
    assert watching.returncode == 0 and "Traceback" not in err, err
    for first in (0, 6):  # each table: its header and a line a joint, then a blank line
        assert [line.split()[0] for line in tables[first:first + 5]] == ["joint", *ARM4.joint_names], tables
    assert tables[5] == "\n"


def test_two_arms_run_at_the_same_time_from_one_client(hub, short):
    """One process, one arm each: `right` runs its file from start to end while `left` moves (it was
    seen moving before, and is stopped only after): what it prints is what a local run prints."""
    local = armctl_here("run", str(short))
    with RemoteArm("left", hub) as left, RemoteArm("right", hub) as right:
        waving = threading.Thread(target=left.run, args=(WAVE,))
        waving.start()
        try:
            wait_for(lambda: left.state()["state"] == "running", "saw left running")
            lines: list[tuple[str, str]] = []
            result = right.run(short, on_output=lambda stream, line: lines.append((stream, line)))
        finally:
            left.stop("the test")
            waving.join(timeout=END_TIMEOUT)
    assert result.end == "completed" and result.exit_code == 0, lines
    assert result.summary["stopped"] == "completed"
    shown = [line for stream, line in lines if stream == "stdout"]
    assert shown[shown.index("<remote> on armctl-4 (simulation):") + 1].startswith("completed: ")
    assert [re.sub(r"[\d.]+", "N", line) for line in shown[-8:]] == \
        [re.sub(r"[\d.]+", "N", line) for line in local.stdout.splitlines()[-8:]]


@pytest.mark.parametrize("args, said", [
    (["run", "short.yaml", "--remote", "left", "--port", "/dev/ttyUSB0"], "--port with --remote: "),
    (["run", "short.yaml", "--remote", "left", "--log", "a.csv"], "--log with --remote: "),
    (["run", "short.yaml", "--detach"], "armctl: --detach goes with --remote NAME"),
    (["run", "missing.yaml", "--remote", "left"], "missing.yaml: cannot read the file: No such file or directory\n"),
    (["read"], "armctl read: --arm ARM is required (or --remote NAME)"),
    (["scan"], "armctl scan: --port DEV is required (or --remote)"),
    (["serve", "--arm", "armctl-4", "--name", "x", "--zenoh-config", "missing.json5"],
     "--zenoh-config missing.json5: no such file"),
    (["serve", "--arm", "armctl-4", "--name", "x", "--zenoh-config", "short.yaml"], "--zenoh-config short.yaml: "),
])
def test_bad_input_is_one_clear_line_and_exit_2(short, args, said):
    done = armctl_here(*args, cwd=short.parent)
    assert done.returncode == 2, (done.stdout, done.stderr)
    assert done.stderr.startswith(said) and done.stderr.count("\n") == 1, done.stderr
    assert "Traceback" not in done.stderr


@pytest.mark.parametrize("command", [["serve", "--arm", "armctl-4", "--name", "x"], ["scan", "--remote"],
                                     ["read", "--remote", "x"]])
def test_without_the_remote_extra_serve_and_the_clients_say_how_to_install_it(monkeypatch, command):
    monkeypatch.setitem(sys.modules, "zenoh", None)  # import zenoh fails, as where it is not installed
    done = armctl_here(*command)
    assert done.returncode == 2
    assert done.stderr.strip() == ("armctl: armctl serve (with its --remote clients) needs eclipse-zenoh, not "
                                   "installed: pip install 'armctl[remote]'; nothing was moved")


def test_a_server_gone_mid_run_is_a_fault_for_its_client():
    port = free_port()
    doomed = Served("--name", "doomed", "--arm", "armctl-4", "--sim", "--listen", endpoint(port))
    hub = Endpoints((endpoint(port),))
    events = Events(hub, "doomed")
    running = client("run", LONG, "--remote", "doomed", "--connect", endpoint(port))
    try:
        events.next("progress")
        doomed.end(signal.SIGKILL)
        out, err = running.communicate(timeout=END_TIMEOUT)
    finally:
        events.close()
        running.kill()
    assert running.returncode == 1, (out, err)
    assert err.strip().splitlines()[-1] == ("armctl: fault: the served arm doomed went away during run 1 (its `armctl "
                                            "serve` ended, or its machine cannot be reached): how the run ended is not "
                                            "known here")


BAD = {
    "unreachable.yaml": """arm: armctl-4
units: deg
waypoints:
  - name: far
    tool: [2.0, 0, 0.2]
""",
    "broken.yaml": "arm: armctl-4\nwaypoints:\n  - shoulder: {euler: [0, 0\n",
    "no-such-key.yaml": "arm: armctl-4\nwaypoints:\n  - name: a\n    wrist: {angle: 3}\n",
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_a_refused_file_gives_exit_2_and_the_messages_of_plan(hub, tmp_path, name):
    path = tmp_path / name
    path.write_text(BAD[name])
    planned = armctl_here("plan", str(path))
    assert planned.returncode == 2
    done = armctl_here("run", str(path), "--remote", "left", *connect(hub))
    assert done.returncode == 2, done.stderr
    assert done.stdout == ""
    assert done.stderr == planned.stderr.replace(str(path), "<remote>")


def test_a_file_for_another_arm_is_not_sent(hub, tmp_path):
    path = tmp_path / "six.yaml"
    path.write_text(VIEWS_MOTION.replace("arm: armctl-4", "arm: armctl-6"))
    done = armctl_here("run", str(path), "--remote", "left", *connect(hub))
    assert done.returncode == 2
    assert done.stderr.strip() == (f"{path}: the file's arm is armctl-6 (armctl-6), but the arm served as left is "
                                   "armctl-4; give a file for armctl-4, or serve armctl-6; nothing was sent")


def test_one_motion_at_a_time(hub, short):
    with RemoteArm("left", hub) as left:
        first = threading.Thread(target=left.run, args=(WAVE,), kwargs={"detach": True})
        events = Events(hub, "left")
        try:
            first.start()
            accepted = events.next("accepted")
            second = armctl_here("run", str(short), "--remote", "left", *connect(hub))
            left.stop()
            ended = events.next("end")
        finally:
            events.close()
        first.join()
    assert second.returncode == 2
    assert second.stderr.strip() == (f"armctl: left is busy: run {accepted['run']} is in progress; one motion "
                                     "at a time: wait for its end (armctl/left/events) or stop it; nothing was moved")
    assert ended["end"] == "stopped" and ended["exit_code"] == 1 and ended["run"] == accepted["run"]


def test_a_detached_run_goes_on_without_its_client(hub, short):
    events = Events(hub, "right")
    try:
        done = armctl_here("run", str(short), "--remote", "right", "--detach", *connect(hub))
        assert done.returncode == 0, done.stderr
        accepted = events.next("accepted")
        assert accepted["detach"] is True
        assert done.stdout.startswith(f"run {accepted['run']} on right accepted, detached")
        ended = events.next("end")
    finally:
        events.close()
    assert (ended["run"], ended["end"], ended["exit_code"]) == (accepted["run"], "completed", 0)


@pytest.mark.parametrize("gone", [signal.SIGKILL, signal.SIGSTOP], ids=["killed", "frozen"])
def test_the_arm_stops_when_the_client_that_started_the_run_is_killed_or_goes_silent(hub, gone):
    """Killed, its connection closes; frozen (as a machine gone off the network), its 1 s lease runs out."""
    events = Events(hub, "right")
    running = client("run", LONG, "--remote", "right", *connect(hub))
    try:
        accepted = events.next("accepted")
        events.next("progress")  # moving
        running.send_signal(gone)
        ended = events.next("end")
    finally:
        events.close()
        running.kill()
        running.wait(timeout=30)
    assert ended["run"] == accepted["run"]
    assert (ended["end"], ended["exit_code"]) == ("stopped", 1)
    assert ended["summary"]["reason"] == f"the client of run {accepted['run']} disappeared"
    assert ended["summary"]["cycles"] < ended["summary"]["planned_cycles"]
    with RemoteArm("right", hub) as right:
        assert right.state()["state"] == "idle"


def test_ctrl_c_at_the_client_stops_the_served_run_as_it_stops_a_local_one(hub):
    events = Events(hub, "right")
    running = client("run", LONG, "--remote", "right", *connect(hub))
    try:
        events.next("progress")
        events.next("progress")  # moving, and its client following the events
        running.send_signal(signal.SIGINT)
        out, err = running.communicate(timeout=END_TIMEOUT)
        ended = events.next("end")
    finally:
        events.close()
        running.kill()
    assert running.returncode == 1, (out, err)
    assert err.strip().splitlines()[-1] == \
        "armctl: interrupted (stop requested by Ctrl-C at the client): motion stopped; torque off", (out, err)
    assert ended["end"] == "stopped" and "Traceback" not in err, ended


def test_a_client_waits_through_a_quiet_run_while_its_arm_is_there(hub, monkeypatch):
    """No event for a while (a long lead-in being planned): the client looks, finds the arm, waits on."""
    from armctl.remote import client as remote_client

    monkeypatch.setattr(remote_client, "QUIET", 0.05)
    arrived: queue.Queue = queue.Queue()
    end = {"event": "end", "run": 7, "end": "completed", "exit_code": 0, "summary": None}
    later = threading.Timer(0.5, lambda: arrived.put(json.dumps(end)))
    with RemoteArm("left", hub) as arm:
        later.start()
        result = arm._follow(7, arrived, None, None)
    assert result == (7, "completed", 0, None)


def test_no_served_arm_reachable_is_exit_2_naming_the_endpoints(hub, short):
    nowhere = endpoint(free_port())
    done = armctl_here("run", str(short), "--remote", "left", "--connect", nowhere)
    assert done.returncode == 2
    assert done.stderr.startswith(f"armctl: no served arm left reachable: cannot connect to {nowhere}: "), done.stderr
    assert done.stderr.rstrip().endswith("; nothing was moved")
    done = armctl_here("read", "--remote", "nobody", *connect(hub))
    assert done.returncode == 2
    assert done.stderr.strip() == (f"armctl: no served arm nobody reachable through {hub.connect[0]} (served there: "
                                   "left, right); nothing was moved")


def test_a_second_serve_of_a_name_already_served_is_refused(hub):
    done = armctl_here("serve", "--arm", "armctl-4", "--sim", "--name", "left", *connect(hub),
                       "--listen", endpoint(free_port()))
    assert done.returncode == 2
    assert done.stderr.startswith("armctl serve: an arm is already served as left (through "), done.stderr


def test_the_python_api_reads_state_and_joint_states(hub):
    with RemoteArm("left", hub) as arm:
        state = arm.state()
        message = next(arm.joint_states(timeout=30))
    assert state.keys() >= {"name", "arm", "joints", "position", "readings", "state"}
    assert (state["name"], state["arm"]) == ("left", "armctl-4")
    assert list(message.name) == state["joints"] and len(message.position) == 4


# -- the stop's torque policy, read back off a served `armctl emulate` --------------------------

def test_stop_mid_run_on_a_served_bus_applies_the_runs_torque_policy(patient_sdk):
    """--hold: the stopped arm holds (torque on, read off the emulator); without it torque goes off.
    The serve is killed (-9) before the read-back, so its own exit cannot be what set the torque."""
    from tests.cli.test_cli_bus import emulated, torque_states

    emulator, device = emulated()
    port = free_port()
    try:
        for hold, expected in ((["--hold"], [1, 1, 1, 1]), ([], [0, 0, 0, 0])):
            served = Served("--name", "bus", "--arm", "armctl-4", "--port", device, "--listen", endpoint(port))
            hub = Endpoints((endpoint(port),))
            events = Events(hub, "bus")
            try:
                if hold:  # once: the served bus's state has what a local `read --port` shows
                    with RemoteArm("bus", hub) as arm:
                        readings = wait_for(lambda: all(r["voltage"] for r in arm.state()["readings"].values()) and
                                            arm.state()["readings"], "saw the servos' voltage polled")
                    here = json.loads(armctl_here("read", "--remote", "bus", "--json", "--connect",
                                                  endpoint(port)).stdout)
                    assert all(r["temperature"] is not None and r["errors"] == [] for r in readings.values())
                    assert here["joints"].keys() == set(ARM4.joint_names)
                running = client("run", LONG, "--remote", "bus", *hold, "--connect", endpoint(port))
                events.next("accepted")
                events.next("progress")
                with RemoteArm("bus", hub) as arm:
                    assert arm.state()["state"] == "running"
                    arm.stop("the test")
                out, err = running.communicate(timeout=END_TIMEOUT)
                ended = events.next("end")
            finally:
                events.close()
                served.end(signal.SIGKILL)
            assert running.returncode == 1, (out, err)
            torque = "held" if hold else "off"
            assert err.strip().splitlines()[-1] == \
                f"armctl: interrupted (stop requested by the test): motion stopped; torque {torque}"
            assert ended["summary"]["torque"] == torque
            assert torque_states(device, ARM4) == expected
    finally:
        emulator.terminate()
        emulator.wait(timeout=30)


# -- zero configuration, on the machine's port 7447 ---------------------------------------------

def test_zero_configuration_two_serves_and_a_client_find_each_other_on_7447(short):
    ZERO_CONFIG_LOCK.touch(exist_ok=True)
    with open(ZERO_CONFIG_LOCK) as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # other test runs on this machine wait here
        if not port_free(7447):
            pytest.skip("port 7447 is taken on this machine by something else")
        first = Served("--name", "zero_a", "--arm", "armctl-4", "--sim")
        second = Served("--name", "zero_b", "--arm", "armctl-4", "--sim")
        try:
            assert f"listening on {DEFAULT_ENDPOINT}" in first.first
            assert f"connected to {DEFAULT_ENDPOINT}" in second.first
            done = armctl_here("scan", "--remote")
            assert done.returncode == 0, done.stderr
            assert [line.split()[0] for line in done.stdout.splitlines()[1:]] == ["zero_a", "zero_b"]
        finally:
            for served in (second, first):
                code, out, err = served.end()
                assert code == 0, err
    assert os.path.exists(ZERO_CONFIG_LOCK)
