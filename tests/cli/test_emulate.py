"""`armctl emulate`: prints the port, serves until a signal, writes its stats; bad input exits 2."""

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from dynamixel_sdk import COMM_SUCCESS, PacketHandler, PortHandler

REPO = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.usefixtures("patient_sdk")


def _emulate(*args):
    env = dict(os.environ, PYTHONPATH=str(REPO))
    return subprocess.Popen([sys.executable, "-m", "armctl", "emulate", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, cwd=REPO)


@pytest.mark.parametrize("stop", [signal.SIGTERM, signal.SIGINT])
def test_cli_prints_the_port_serves_and_writes_stats_on_exit(tmp_path, stop):
    stats = tmp_path / "stats.json"
    process = _emulate("--arm", "armctl-4", "--ideal", "--latency", "1", "--stats", str(stats))
    try:
        device = process.stdout.readline().strip()
        assert device.startswith("/dev/pts/")
        port = PortHandler(device)
        assert port.openPort()
        ph = PacketHandler(2.0)
        found, result = ph.broadcastPing(port)
        assert (result, sorted(found)) == (COMM_SUCCESS, [1, 2, 3, 4])
        port.closePort()
    finally:
        process.send_signal(stop)
        assert process.wait(timeout=10) == 0
    assert json.loads(stats.read_text()) == {"PING": 1}


@pytest.mark.parametrize("args, message", [
    (["--drop", "2"], "argument --drop: expected a fraction in [0, 1], got 2"),
    (["--remove-servo", "x"], "argument --remove-servo: expected ID@T (servo id, seconds), e.g. 3@2.5; got 'x'"),
    (["--error", "1:1@0"], "argument --error: hardware error bit must be one of [0, 2, 3, 4, 5]"),
    (["--ideal", "--remove-servo", "9@1"], "armctl emulate: no servo with id 9 in arm armctl-4; ids: 1, 2, 3, 4"),
    (["--arm", "nope"], "armctl emulate: nope: no such arm file or preset; presets: armctl-4"),
])
def test_cli_bad_input_exits_2_with_a_message(args, message):
    process = _emulate(*args)
    out, err = process.communicate(timeout=20)
    assert process.returncode == 2 and out == ""
    assert message in err
