"""`VirtualBus` serves from a process of its own: this interpreter is left as it was, the
Python API reaches the servos over there, and the server goes when its parent goes."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from armctl.config import load_arm
from armctl.emulator import VirtualBus
from armctl.errors import HardwareError

REPO = Path(__file__).resolve().parents[2]
ARM = load_arm("armctl-4")


def alive(pid: int) -> bool:
    """True while process `pid` runs (a zombie, exited but not yet reaped by its new parent, does not)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return False
    return state != "Z"


def test_the_bus_serves_from_a_child_and_changes_nothing_here():
    interval = sys.getswitchinterval()
    with VirtualBus(ARM) as bus:
        assert sys.getswitchinterval() == interval
        assert bus.serving and bus.port.startswith("/dev/")
        child = bus._pid
        assert child != os.getpid() and alive(child)
        servo = bus.servo(3)
        assert servo.get("ID") == 3 and servo.model.name == "XM430-W350" and servo.torque_on is False
        servo.set("LED", 1)
        assert bus.servo(3).table[servo.model.register("LED").address] == 1  # the table came back as a copy
        with pytest.raises(KeyError, match=r"no servo 9 on the bus"):
            bus.servo(9)
        with pytest.raises(AttributeError, match="changed through its methods"):
            servo.offset = 1.0
        assert bus.backend.read().position.shape == (4,)
    assert not alive(child) and not bus.serving


def test_a_bad_bus_is_refused_here_before_anything_forks():
    other = load_arm("armctl-6")
    from armctl.hardware import ProfileBackend

    with pytest.raises(HardwareError, match="the backend's joints .* are not the arm's"):
        VirtualBus(ARM, backend=ProfileBackend(other))


def test_the_server_goes_when_its_parent_goes_without_stopping_it():
    script = ("import os, sys\n"
              "from armctl.config import load_arm\n"
              "from armctl.emulator import VirtualBus\n"
              "bus = VirtualBus(load_arm('armctl-4')).start()\n"
              "print(bus._pid, flush=True)\n"
              "os._exit(0)\n")  # no stop(), no exit handlers
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=REPO, timeout=60,
                          env=dict(os.environ, PYTHONPATH=str(REPO)))
    assert done.returncode == 0, done.stderr
    child = int(done.stdout.split()[0])
    deadline = time.monotonic() + 10.0
    while alive(child) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not alive(child)
