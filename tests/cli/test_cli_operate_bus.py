"""`armctl read / torque / move / reboot / scan --arm` against one `armctl emulate` (the MuJoCo
armctl-4 behind the virtual bus, a process of its own). `move` and `read --json` run as subprocesses
(the whole command line); the others in-process through `armctl.cli.main` (each subprocess costs
seconds of imports on a loaded machine). What the commands say is checked against the servos'
registers read straight off the bus with dynamixel-sdk, not against armctl's own reading."""

from __future__ import annotations

import json
import math
import time

import numpy as np
import pytest
from dynamixel_sdk import COMM_SUCCESS, PortHandler, Protocol2PacketHandler

from armctl.cli import main
from armctl.config import find_arm, load_arm
from armctl.dynamixel.units import radians_to_ticks
from tests.cli.test_cli import armctl
from tests.cli.test_cli_bus import emulated, present_angles, torque_states

pytestmark = pytest.mark.usefixtures("patient_sdk")

ARM4 = load_arm(find_arm("armctl-4"))
NAMES = ARM4.joint_names
ONE_DEGREE = math.radians(1.0)
TICK = 2 * math.pi / 4096  # [rad]
TORQUE_ENABLE, HARDWARE_ERROR_STATUS, GOAL_POSITION, BAUD_RATE = 64, 70, 116, 8  # e-manual addresses


def wait_until_still(device: str) -> None:
    """Return once the limp arm has stopped falling (two reads 0.1 s apart agree): a move planned from
    where a falling arm was would be refused as starting away from it."""
    before = present_angles(device, ARM4)
    for _ in range(200):  # a bound on polls, not a timing assertion
        time.sleep(0.1)
        now = present_angles(device, ARM4)
        if np.array_equal(now, before):
            return
        before = now
    raise AssertionError("the emulated arm never came to rest")


@pytest.fixture(scope="module")
def device():
    """One emulator for the module: armctl-4's servos on a pty, the limp arm at rest."""
    import dynamixel_sdk.port_handler

    emulator, path = emulated()
    with pytest.MonkeyPatch.context() as patch:  # the conftest's patient_sdk, for this module-scoped wait
        patch.setattr(dynamixel_sdk.port_handler, "LATENCY_TIMER", 100)
        wait_until_still(path)
    yield path
    emulator.terminate()
    emulator.wait(timeout=30)


def on_bus(device: str, *args: str):
    """`armctl ARGS --arm armctl-4 --port DEVICE` as a subprocess."""
    return armctl(*args, "--arm", "armctl-4", "--port", device)


def in_process(capsys, *args: str) -> tuple[int, str, str]:
    """(exit code, stdout, stderr) of `armctl ARGS` run through `armctl.cli.main`."""
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def bus_in_process(capsys, device: str, *args: str) -> tuple[int, str, str]:
    return in_process(capsys, *args, "--arm", "armctl-4", "--port", device)


def read_sample(device: str) -> dict:
    result = on_bus(device, "read", "--json")
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert len(lines) == 1
    return json.loads(lines[0])


def sdk_port(device: str, baud: int = 1_000_000):
    port = PortHandler(device)
    assert port.openPort() and port.setBaudRate(baud)
    return port, Protocol2PacketHandler()


def test_move_ends_on_the_asked_angles_with_the_others_unchanged_and_torque_on(device, capsys):
    result = on_bus(device, "move", "--pose", "home")
    assert result.returncode == 0, result.stderr
    assert "torque: held" in result.stdout
    np.testing.assert_allclose(present_angles(device, ARM4), 0.0, atol=ONE_DEGREE)
    code, out, err = bus_in_process(capsys, device, "move", "shoulder_yaw=20", "elbow_pitch=-30")
    assert code == 0, err
    assert "move shoulder_yaw=20 elbow_pitch=-30 on armctl-4 (port " in out
    np.testing.assert_allclose(present_angles(device, ARM4), np.radians([20, 0, 0, -30]), atol=ONE_DEGREE)
    assert torque_states(device, ARM4) == [1, 1, 1, 1]  # a jog does not drop the arm
    sample = read_sample(device)  # the holding arm, read twice: within a tick of the bus's own numbers
    assert set(sample) == {"t", "joints"} and list(sample["joints"]) == list(NAMES)
    positions = [sample["joints"][name]["position"] for name in NAMES]
    np.testing.assert_allclose(positions, present_angles(device, ARM4), atol=TICK)
    for name in NAMES:
        joint = sample["joints"][name]
        assert set(joint) == {"position", "velocity", "current", "temperature", "voltage", "errors"}
        assert joint["temperature"] == 25.0 and joint["voltage"] == pytest.approx(12.0) and joint["errors"] == []
    code, out, err = bus_in_process(capsys, device, "read", "--units", "deg")
    assert code == 0, err
    row = next(line for line in out.splitlines() if line.startswith("shoulder_yaw"))
    assert abs(float(row.split()[1]) - 20.0) < 1.0


def test_torque_of_a_subset_is_read_back_off_the_bus(device, capsys):
    code, _, err = bus_in_process(capsys, device, "torque", "off")
    assert code == 0, err
    assert torque_states(device, ARM4) == [0, 0, 0, 0]
    code, out, err = bus_in_process(capsys, device, "torque", "on", "shoulder_yaw", "elbow_pitch")
    assert code == 0, err
    assert torque_states(device, ARM4) == [1, 0, 0, 1]
    assert out.split() == ["shoulder_yaw", "torque", "on", "shoulder_pitch", "torque", "off",
                           "shoulder_roll", "torque", "off", "elbow_pitch", "torque", "on"]
    code, _, err = bus_in_process(capsys, device, "torque", "off", "elbow")
    assert code == 2 and "unknown joint(s) elbow" in err
    assert torque_states(device, ARM4) == [1, 0, 0, 1]  # nothing switched
    assert bus_in_process(capsys, device, "torque", "off")[0] == 0


def test_reboot_clears_the_overload_of_a_servo_driven_into_its_stop(device, capsys):
    port, handler = sdk_port(device)
    try:  # the elbow driven 25° past its 145° limit: stall torque at the hard stop, overload after 1 s
        assert handler.write1ByteTxRx(port, 4, TORQUE_ENABLE, 1)[0] == COMM_SUCCESS
        assert handler.write4ByteTxRx(port, 4, GOAL_POSITION, radians_to_ticks(math.radians(170)))[0] == COMM_SUCCESS
        for _ in range(400):  # a bound on polls, not a timing assertion
            status, result, _ = handler.read1ByteTxRx(port, 4, HARDWARE_ERROR_STATUS)
            if result == COMM_SUCCESS and status:
                break
            time.sleep(0.05)
        assert status == 0x20, status
    finally:
        port.closePort()
    code, out, err = bus_in_process(capsys, device, "read", "--json")
    assert code == 0, err
    sample = json.loads(out)
    assert sample["joints"]["elbow_pitch"]["errors"] == ["overload"]
    assert [sample["joints"][name]["errors"] for name in NAMES[:3]] == [[], [], []]
    code, out, err = bus_in_process(capsys, device, "reboot")
    assert code == 0, err
    assert out.strip() == "elbow_pitch (id 4): rebooted, cleared: overload; torque off"
    code, out, err = bus_in_process(capsys, device, "read", "--json")
    assert code == 0, err
    assert all(joint["errors"] == [] for joint in json.loads(out)["joints"].values())
    code, out, _ = bus_in_process(capsys, device, "reboot")
    assert code == 0 and out.strip() == "no servo reports a hardware error; nothing was rebooted"


def test_scan_arm_names_a_missing_servo_a_wrong_model_a_wrong_baud_and_a_stray(device, tmp_path, capsys):
    text = find_arm("armctl-4").read_text()
    text = text.replace("servo: {id: 2, model: XM430-W350", "servo: {id: 2, model: XM430-W210")
    text = text.replace("servo: {id: 3,", "servo: {id: 9,")
    (tmp_path / "wrong.yaml").write_text(text)
    code, out, err = in_process(capsys, "scan", "--arm", "armctl-4", "--port", device)
    assert code == 0 and out.splitlines()[-1] == "the bus matches the arm file", err
    port, handler = sdk_port(device)
    try:
        assert handler.write1ByteTxRx(port, 4, TORQUE_ENABLE, 0)[0] == COMM_SUCCESS  # the EEPROM unlocked
        assert handler.write1ByteTxRx(port, 4, BAUD_RATE, 1)[0] == COMM_SUCCESS  # 57600 bit/s from now
    finally:
        port.closePort()
    try:
        code, out, err = in_process(capsys, "scan", "--arm", str(tmp_path / "wrong.yaml"), "--port", device)
    finally:
        port, handler = sdk_port(device, 57600)
        try:
            assert handler.write1ByteTxRx(port, 4, BAUD_RATE, 3)[0] == COMM_SUCCESS  # back to 1 Mbit/s
        finally:
            port.closePort()
    assert code == 1, err
    lines = out.splitlines()
    assert lines[1] == "  shoulder_yaw    id   1  found XM430-W350, firmware 45"
    assert lines[2].startswith("  shoulder_pitch  id   2  wrong model: the bus reports XM430-W350; set `model: "
                               "XM430-W350` for joint shoulder_pitch")
    assert lines[3].startswith("  shoulder_roll   id   9  missing: no servo 9 answers at any baud rate")
    assert lines[4] == ("  elbow_pitch     id   4  wrong baud: answers at 57600 bit/s, not 1000000; set its Baud "
                        f"Rate to 1000000: connect it alone, then `armctl setup --arm {tmp_path / 'wrong.yaml'} "
                        f"--port {device} --joint elbow_pitch`")
    assert lines[5].startswith("  (none)          id   3  not in the arm file: XM430-W350")
    assert "the bus differs from the arm file" in err


def test_a_missing_port_is_a_setup_problem_for_every_bus_command(tmp_path, capsys):
    for command in (("read",), ("torque", "on"), ("reboot",), ("scan",)):
        code, _, err = in_process(capsys, *command, "--arm", "armctl-4", "--port", str(tmp_path / "ttyUSB9"))
        assert code == 2, (command, err)
        assert "ttyUSB9" in err and "Traceback" not in err
