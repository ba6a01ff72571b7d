"""Every command the README shows runs here: the `armctl` lines (the hardware ones against the
virtual bus standing in for the port) and the Python example. The two set-up commands
(fresh venv + pip install) are what `.ci/run` itself does."""

from __future__ import annotations

import os
import re
import shlex
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import armctl_here

REPO = Path(__file__).resolve().parents[1]
README = (REPO / "README.md").read_text()
PORTS = ("/dev/pts/5", "/dev/ttyUSB0")  # the README's example devices: the emulator's here
YOUR_WAYPOINTS = """\
arm: armctl-4
units: deg
waypoints:
  - name: raise
    shoulder: {euler: [20, -30, 0], seq: ZYX}
    elbow: {angle: -30}
  - name: back
    duration: 0.8
    shoulder: {euler: [0, 0, 0], seq: ZYX}
    elbow: {angle: 0}
"""


def readme_commands() -> list[str]:
    """`armctl ...` commands in the README's shell blocks and inline code, in order, once each."""
    found = []
    for block in re.findall(r"```sh\n(.*?)```", README, flags=re.S):
        for line in block.splitlines():
            line = line.split("  #")[0].strip()
            if line.startswith("armctl "):
                found.append(line)
    for inline in re.findall(r"`(armctl [^`]+)`", README):
        if len(inline.split()) > 2:  # a command with arguments, not a mention such as `armctl plan`
            found.append(inline.strip())
    commands = []
    for command in found:
        if command not in commands:
            commands.append(command)
    return commands


def python_example() -> str:
    blocks = re.findall(r"```python\n(.*?)```", README, flags=re.S)
    assert len(blocks) == 1
    return blocks[0]


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    """A folder like a clone: the README's relative paths resolve, its outputs land here."""
    folder = tmp_path_factory.mktemp("readme")
    (folder / "configs").symlink_to(REPO / "configs")
    # the README's calibrate writes my-arm.yaml; the commands after it also run without it (-k)
    (folder / "my-arm.yaml").write_text((REPO / "configs" / "arms" / "armctl-4.yaml").read_text())
    (folder / "your-waypoints.yaml").write_text(YOUR_WAYPOINTS)  # short: the README runs it at a quarter speed
    return folder


def emulator(*options: str):
    """`armctl emulate --arm armctl-4 OPTIONS` in the background: yields its device path."""
    process = subprocess.Popen([sys.executable, "-m", "armctl", "emulate", "--arm", "armctl-4", *options],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO,
                               stdin=subprocess.DEVNULL, env=dict(os.environ, PYTHONPATH=str(REPO)))
    device = process.stdout.readline().strip()
    assert device.startswith("/dev/"), process.stderr.read() if process.poll() is not None else device
    yield device
    process.send_signal(signal.SIGTERM)
    process.wait(timeout=30)
    assert process.returncode == 0


@pytest.fixture(scope="module")
def virtual_bus(workdir):
    """The MuJoCo arm's bus: the port of every README command but the two below."""
    yield from emulator()


@pytest.fixture(scope="module")
def lone_servo_bus():
    """`armctl setup` meets one servo as shipped (id 1 at 57600 bit/s), the README's elbow_pitch."""
    yield from emulator("--ideal", "--lone-servo", "elbow_pitch")


@pytest.fixture(scope="module")
def resting_bus():
    """`armctl calibrate` reads an arm held in its zero pose: ideal servos, which start there and stay."""
    yield from emulator("--ideal")


# the commands that render (MuJoCo picks its OpenGL when first imported: MUJOCO_GL=egl here) run
# in a process of their own; the others in this one (conftest.armctl_here)
OWN_PROCESS = ("--video", "--snapshot", "--viewer", "--rerun")


BUSES = {"armctl setup": "lone_servo_bus", "armctl calibrate": "resting_bus"}  # else virtual_bus
ANSWERS = {"armctl calibrate": "\n" * 16}  # Enter at every prompt: the pose held, no joint moved


def test_the_readme_shows_the_documented_commands():
    commands = " ".join(readme_commands())
    for sub in ("armctl run", "armctl plan", "armctl check", "armctl scan", "armctl emulate"):
        assert sub in commands


def served(command: str) -> bool:
    """A command of a served arm: docs/remote.md shows it and tests/remote/test_remote_docs.py runs it."""
    return command.startswith("armctl serve") or " --remote" in command


@pytest.mark.parametrize("command", readme_commands())
def test_readme_command_runs(command, workdir, request):
    if command.startswith("armctl emulate"):  # serves until stopped: the fixture runs it
        assert command == "armctl emulate --arm armctl-4"
        return
    if served(command):
        assert command in (REPO / "docs" / "remote.md").read_text()
        return
    prefix = " ".join(command.split()[:2])
    bus = request.getfixturevalue(BUSES.get(prefix, "virtual_bus"))
    for port in PORTS:
        command = command.replace(port, bus)
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"), PYTHONPATH=str(REPO))
    argv = shlex.split(command)
    if "--watch" in argv:  # refreshes until Ctrl-C: one table, then Ctrl-C, which ends it cleanly
        watching = subprocess.Popen([sys.executable, "-m", *argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                    text=True, cwd=workdir, env=env, stdin=subprocess.DEVNULL)
        first = watching.stdout.readline()
        watching.send_signal(signal.SIGINT)
        out, err = watching.communicate(timeout=60)
        assert first.startswith("joint") and watching.returncode == 0, (command, first, out[-2000:], err[-2000:])
        assert "Traceback" not in err
        return
    if any(flag in argv for flag in OWN_PROCESS):
        result = subprocess.run([sys.executable, "-m", *argv], capture_output=True, text=True, cwd=workdir,
                                timeout=300, env=env, input=ANSWERS.get(prefix, ""))
    else:  # the same main() as `python -m armctl`, without a new interpreter's 2-4 s of start-up
        result = armctl_here(*argv[1:], cwd=workdir, stdin=ANSWERS.get(prefix, ""))
    assert result.returncode == 0, (command, result.stdout[-2000:], result.stderr[-2000:])
    assert "Traceback" not in result.stderr
    for flag in ("--plot", "--csv", "--log", "--snapshot", "--rerun-save", "--video", "--out"):
        if flag in argv:
            output = workdir / argv[argv.index(flag) + 1]
            if flag == "--snapshot" and "no snapshot" in result.stderr:
                pytest.skip(f"offscreen OpenGL is not available here: {result.stderr.strip()}")
            assert output.stat().st_size > 0, (command, flag)


def test_readme_python_example_runs(workdir):
    result = subprocess.run([sys.executable, "-c", python_example()], capture_output=True, text=True,
                            cwd=workdir, timeout=300, env=dict(os.environ, PYTHONPATH=str(REPO)))
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("completed:")
