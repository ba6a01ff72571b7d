"""The ideal-profile servos: each enabled joint follows a time-optimal trapezoid to its goal."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import mixed_arm

from armctl.dynamixel.table import MODELS_BY_NAME
from armctl.errors import InputError
from armctl.hardware.profile import ProfileBackend


@pytest.mark.parametrize("distance", [1.5, 0.1])
def test_profile_backend_follows_the_trapezoid(distance):
    """Time to the goal: d/v + v/a when cruise speed is reached, else 2 sqrt(d/a)."""
    arm = mixed_arm()
    backend = ProfileBackend(arm)
    backend.connect()
    backend.enable(["j0"])
    backend.command(np.array([distance, 0.0, 0.0]))
    v, a = min(3.0, MODELS_BY_NAME["XM430-W350"].max_velocity), 30.0
    expected = distance / v + v / a if distance > v * v / a else 2 * np.sqrt(distance / a)
    t, peak = 0.0, 0.0
    while backend.read().position[0] != distance and t < 2.0:
        t += 1e-3
        backend.wait_until(t)
        peak = max(peak, backend.read().velocity[0])
    assert t == pytest.approx(expected, abs=1.5e-3)
    assert peak <= v + 1e-9 and (distance < v * v / a or peak == pytest.approx(v))
    assert backend.read().position[1] == 0.0 and backend.now() == pytest.approx(t)  # j1 was not enabled


def test_profile_backend_checks_its_inputs():
    arm = mixed_arm()
    with pytest.raises(ValueError, match=r"initial: expected 3 joint angles, got shape \(2,\)"):
        ProfileBackend(arm, initial=[0.0, 0.0])
    backend = ProfileBackend(arm)
    with pytest.raises(ValueError, match=r"command: expected shape \(3,\) for the joints j0, j1, j2, got \(4,\)"):
        backend.command(np.zeros(4))
    with pytest.raises(InputError, match=r"unknown joint\(s\) elbow; the arm mixed has: j0, j1, j2"):
        backend.enable(["elbow"])


@settings(max_examples=20, deadline=None)  # 1000 steps each
@given(st.floats(-2.0, 2.0), st.floats(-2.0, 2.0), st.floats(0.0, 0.4))
def test_profile_replans_from_motion_within_its_limits(first, second, switch):
    """A goal changed mid-move: speed and acceleration stay within limits, the joint rests at the goal."""
    arm = mixed_arm()
    backend = ProfileBackend(arm)
    backend.connect()
    backend.enable(["j0"])
    backend.command(np.array([first, 0.0, 0.0]))
    vmax, amax, dt = min(3.0, MODELS_BY_NAME["XM430-W350"].max_velocity), 30.0, 2.5e-3
    velocities = []
    for k in range(1000):  # 2.5 s: the longest move, 4 rad after a switch at 0.4 s, takes < 2 s
        if k == round(switch / dt):
            backend.command(np.array([second, 0.0, 0.0]))
        backend.wait_until(k * dt)
        velocities.append(backend.read().velocity[0])
    velocities = np.array(velocities)
    assert np.all(np.abs(velocities) <= vmax + 1e-9)
    assert np.all(np.abs(np.diff(velocities)) <= amax * dt + 1e-9)
    assert backend.read().position[0] == pytest.approx(second, abs=1e-9) and velocities[-1] == 0.0


def test_driven_joint_follows_its_setpoint_up_to_the_no_load_speed_and_pushes_at_a_hard_stop():
    """`drive` (the virtual bus's servos): an ideal follower capped at the servo's no-load speed, stopped by
    the joint's range (+-2.5 rad) with its stall torque."""
    arm = mixed_arm()
    backend = ProfileBackend(arm, load=[0.2, 0.0, 0.0])
    backend.connect()
    backend.enable(["j0"])
    model = MODELS_BY_NAME["XM430-W350"]
    backend.drive([0.01, 1.0, 0.0])  # j1 has torque off: it stays
    backend.wait_until(0.01)
    state = backend.read()
    assert state.position[0] == pytest.approx(0.01) and state.velocity[0] == pytest.approx(1.0)
    assert state.position[1] == 0.0 and state.effort[0] == 0.2  # free: the load it holds
    backend.drive([3.0, 0.0, 0.0])  # beyond the hard stop
    backend.wait_until(0.11)
    assert backend.read().velocity[0] == pytest.approx(model.max_velocity)  # capped: 4.8 rad/s
    backend.wait_until(2.0)
    state = backend.read()
    assert state.position[0] == 2.5 and state.velocity[0] == 0.0 and state.effort[0] == model.stall_torque
    backend.disable(["j0"])
    assert backend.read().effort[0] == 0.0
