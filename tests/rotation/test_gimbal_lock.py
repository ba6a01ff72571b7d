"""The seed paper's gimbal-lock example: interpolating Euler angles strays from the great arc.

Start: intrinsic XYZ angles (0°, 90°, 0°), which sit at the gimbal lock of that sequence.
Goal: the start followed by 90° about the body X axis (q_goal = q_start · q_x(90°)).
Slerp turns the 90° of the great arc at constant speed. Linear interpolation of the Euler
angles, from the start angles to those of the goal, ends in the same orientation but turns
about 116.4° on the way and passes about 31.6° away from the arc. The numbers are computed
with armctl and again with scipy alone.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import from_scipy, to_scipy
from scipy.spatial.transform import Rotation, Slerp

from armctl import rotation
from armctl.errors import GimbalLockWarning

START_ANGLES = np.radians([0.0, 90.0, 0.0])
SEQ = "XYZ"
SAMPLES = np.linspace(0.0, 1.0, 20_001)
EULER_PATH_LENGTH = np.radians(116.4302)   # [rad] measured once with scipy, 20 001 samples
EULER_PATH_STRAY = np.radians(31.5863)     # [rad] largest distance from the slerp arc


@pytest.fixture(scope="module")
def start_goal() -> tuple[np.ndarray, np.ndarray]:
    start = rotation.from_euler(START_ANGLES, SEQ)
    return start, rotation.qmul(start, rotation.from_axis_angle([1.0, 0.0, 0.0], np.pi / 2))


def path_length(qs: np.ndarray) -> float:
    """Sum [rad] of the rotation angles between consecutive samples (n, 4)."""
    return float(rotation.angle_between(qs[:-1], qs[1:]).sum())


def distance_to_arc(p: np.ndarray, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """3-D rotation angle [rad] from orientations p (n, 4) to the nearest point of the shorter
    great arc from q0 to q1, in closed form: on the arc cos φ u0 + sin φ w, φ in [0, Ω], the
    4-D dot with ±p, α cos φ + β sin φ, is largest at an end or at φ = atan2(β, α) (mod π)."""
    u1 = q1 if q0 @ q1 >= 0 else -q1
    omega = np.arctan2(np.linalg.norm(u1 - (q0 @ u1) * q0), q0 @ u1)
    w = rotation.normalize(u1 - (q0 @ u1) * q0)
    alpha, beta = p @ q0, p @ w
    peak = np.mod(np.arctan2(beta, alpha), np.pi)
    candidates = np.stack([np.zeros_like(peak), np.full_like(peak, omega), np.clip(peak, 0.0, omega)])
    closest = np.abs(alpha * np.cos(candidates) + beta * np.sin(candidates)).max(axis=0)
    return 2.0 * np.arccos(np.minimum(closest, 1.0))


@pytest.mark.parametrize("outer", [(0.0, 0.0), (30.0, 20.0), (-120.0, 75.0)])
def test_the_start_is_at_gimbal_lock(outer):
    # at a middle angle of 90° only the sum of the outer angles is defined: all these share it
    start = rotation.from_euler(np.radians([outer[0], 90.0, outer[1]]), SEQ)
    with pytest.warns(GimbalLockWarning, match="gimbal lock in Euler sequence 'XYZ'"):
        angles = rotation.to_euler(start, SEQ)
    assert angles[2] == 0.0
    np.testing.assert_allclose(np.degrees(angles[:2]), [sum(outer), 90.0], rtol=0, atol=1e-12)
    assert rotation.angle_between(rotation.from_euler(angles, SEQ), start) < 1e-12


def test_goal_angles_agree_with_scipy(start_goal):
    _, goal = start_goal
    ours = rotation.to_euler(goal, SEQ)
    np.testing.assert_allclose(ours, to_scipy(goal).as_euler(SEQ), rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.degrees(ours), [90.0, 0.0, -90.0], rtol=0, atol=1e-10)


def test_slerp_turns_exactly_the_90_degree_great_arc(start_goal):
    start, goal = start_goal
    assert abs(rotation.angle_between(start, goal) - np.pi / 2) < 1e-12
    arc = rotation.slerp(start, goal, SAMPLES)
    assert abs(path_length(arc) - np.pi / 2) < 1e-9
    assert distance_to_arc(arc, start, goal).max() < 1e-7  # the arc itself: 0 up to arccos rounding


def test_euler_interpolation_turns_further_and_strays_from_the_arc(start_goal):
    start, goal = start_goal
    goal_angles = rotation.to_euler(goal, SEQ)
    path = rotation.from_euler(START_ANGLES + SAMPLES[:, None] * (goal_angles - START_ANGLES), SEQ)
    assert rotation.angle_between(path[-1], goal) < 1e-12  # same end orientation
    assert abs(path_length(path) - EULER_PATH_LENGTH) < np.radians(1e-3)
    assert path_length(path) > np.pi / 2 + np.radians(26)
    assert abs(distance_to_arc(path, start, goal).max() - EULER_PATH_STRAY) < np.radians(1e-3)


def test_the_numbers_with_scipy_alone():
    start = Rotation.from_euler(SEQ, START_ANGLES)
    goal = start * Rotation.from_rotvec([np.pi / 2, 0.0, 0.0])
    goal_angles = goal.as_euler(SEQ)
    path = Rotation.from_euler(SEQ, START_ANGLES + SAMPLES[:, None] * (goal_angles - START_ANGLES))
    assert abs((path[1:] * path[:-1].inv()).magnitude().sum() - EULER_PATH_LENGTH) < np.radians(1e-3)
    arc = Slerp([0.0, 1.0], Rotation.concatenate([start, goal]))(SAMPLES)
    assert abs((arc[1:] * arc[:-1].inv()).magnitude().sum() - np.pi / 2) < 1e-9
    # distance to the arc by brute force over a dense sampling of both (the arc every 0.036°)
    dense_arc = arc[::8]
    stray = max((dense_arc * p.inv()).magnitude().min() for p in path[::50])
    assert abs(stray - EULER_PATH_STRAY) < np.radians(0.01)
    # and scipy's goal is ours, in armctl's order
    ours = rotation.qmul(rotation.from_euler(START_ANGLES, SEQ), rotation.from_axis_angle([1, 0, 0], np.pi / 2))
    assert min(np.abs(from_scipy(goal) - ours).max(), np.abs(from_scipy(goal) + ours).max()) < 1e-15
