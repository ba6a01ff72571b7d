"""The `Backend` contract, one suite run against every backend: same inputs, same errors,
the same `JointState` fields and units (armctl/hardware/backend.py states the contract).

The backends: MuJoCo, Dynamixel through the real dynamixel-sdk over the virtual bus (its
servos are ideal-profile joints), and the ideal-profile backend itself.
"""

from __future__ import annotations

import contextlib
import math

import numpy as np
import pytest

from armctl.config import load_arm
from armctl.emulator import VirtualBus
from armctl.errors import HardwareError, InputError, JointLimitError, ShapeError
from armctl.hardware import Backend, DynamixelBackend, JointState, MujocoBackend, ProfileBackend
from armctl.hardware.backend import LIMIT_SLACK

ARM = load_arm("armctl-4")
NAMES = ", ".join(ARM.joint_names)
KINDS = ("mujoco", "dynamixel", "profile")


@contextlib.contextmanager
def unconnected(kind: str):
    """A backend of ARM that is not connected yet (the virtual bus behind Dynamixel runs)."""
    if kind == "mujoco":
        yield MujocoBackend(ARM)
    elif kind == "profile":
        yield ProfileBackend(ARM)
    else:
        with VirtualBus(ARM) as bus:
            yield DynamixelBackend(ARM, bus.port)


@pytest.fixture(params=KINDS)
def kind(request) -> str:
    return request.param


@pytest.fixture
def backend(kind):
    with unconnected(kind) as fresh, fresh as connected:
        yield connected


def test_it_is_a_backend_and_refuses_everything_before_connect(kind):
    with unconnected(kind) as backend:
        assert isinstance(backend, Backend) and not backend.connected
        calls = [backend.read, backend.enable, backend.disable, lambda: backend.command(np.zeros(4)),
                 lambda: backend.wait_until(1.0)]
        for call in calls:
            with pytest.raises(HardwareError, match=r" is not connected: call connect\(\) first"):
                call()
        backend.close()  # nothing to close: no error
        backend.connect()
        try:
            assert backend.connected
            with pytest.raises(HardwareError, match=r" is already connected$"):
                backend.connect()
        finally:
            backend.close()
        assert not backend.connected
        backend.close()  # twice is fine


def test_as_a_context_manager_it_connects_unless_connected_and_always_closes(kind):
    with unconnected(kind) as backend:
        with backend as entered:
            assert entered is backend and backend.connected
        assert not backend.connected
        backend.connect()
        with backend:  # already connected: entered as it is
            assert backend.connected
        assert not backend.connected
        with pytest.raises(RuntimeError, match="boom"), backend:
            raise RuntimeError("boom")
        assert not backend.connected


def test_read_gives_a_joint_state_in_si_units(backend):
    state = backend.read()
    assert isinstance(state, JointState)
    assert isinstance(state.time, float) and math.isfinite(state.time)
    for field in (state.position, state.velocity, state.effort):
        assert isinstance(field, np.ndarray) and field.shape == (4,) and field.dtype == np.float64
    np.testing.assert_allclose(state.position, 0.0, atol=2 * math.pi / 4096)  # every backend starts at zero
    assert np.all(np.isfinite(state.position)) and np.all(np.isfinite(state.velocity))


def test_joints_are_named_by_none_a_name_or_names(backend):
    backend.enable()
    backend.disable("elbow_pitch")
    backend.enable(["elbow_pitch", "shoulder_yaw"])
    backend.disable(("shoulder_roll",))
    backend.disable()


@pytest.mark.parametrize("joints", ["knee", ["shoulder_yaw", "knee"]])
def test_an_unknown_joint_is_an_input_error_listing_the_joints(backend, joints):
    for call in (backend.enable, backend.disable):
        with pytest.raises(InputError, match=rf"^unknown joint\(s\) knee; the arm armctl-4 has: {NAMES}$"):
            call(joints)


def test_commands_are_checked_before_anything_moves(backend):
    backend.enable()
    with pytest.raises(ShapeError, match=rf"^command: expected shape \(4,\) for the joints {NAMES}, got \(3,\)$"):
        backend.command(np.zeros(3))
    for bad in (math.nan, math.inf, ARM.joints[1].limits[1] + 1e-6):
        positions = np.zeros(4)
        positions[1] = bad
        with pytest.raises(JointLimitError, match=r"^command: joint shoulder_pitch at .* rad is outside its limits "
                                                  r"\[-1.91986, 1.91986\] rad; nothing was moved$") as refused:
            backend.command(positions)
        assert refused.value.joint == "shoulder_pitch" and refused.value.limit == ARM.joints[1].limits
    at_limit = np.zeros(4)
    at_limit[3] = ARM.joints[3].limits[0] - 0.5 * LIMIT_SLACK  # round-off past a limit is not a violation
    backend.command(at_limit)
    with pytest.raises(InputError, match=r"^wait_until: expected a finite time \[s\], got nan$"):
        backend.wait_until(math.nan)


def test_a_commanded_move_arrives_on_the_backend_clock(backend):
    backend.enable()
    start = backend.read()
    goal = np.array([0.1, 0.0, 0.0, 0.0])  # the yaw: a vertical axis, no gravity on it
    backend.command(goal)
    backend.wait_until(start.time + 1.0)
    state = backend.read()
    assert state.time >= start.time + 1.0 and backend.now() >= state.time
    np.testing.assert_allclose(state.position[0], goal[0], atol=0.01)
    assert abs(state.velocity[0]) < 0.05
