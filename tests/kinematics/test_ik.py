"""Orientation IK and position IK of armctl.kinematics.arm, against scipy, brute force and FK."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from armctl import rotation
from armctl.kinematics import planar_ik, spherical_ik
from armctl.kinematics.chain import chain_rotation
from armctl.config.arm import ArmSpec, JointSpec, ServoSpec
from armctl.errors import JointLimitError, PlanningError, ShapeError, UnreachableError
from armctl.kinematics.group_ik import davenport_branches
from armctl.kinematics.arm import GIMBAL_TOLERANCE, Arm
from armctl.kinematics.position_ik import position_layout
from armctl.kinematics.reach import DOWN_ONLY, UP_ONLY, PositionRequest


def wrap(angle):
    """Angles wrapped to (-π, π] [rad]."""
    return np.pi - np.mod(np.pi - angle, 2.0 * np.pi)


PRESETS = ("armctl-4", "armctl-6", "openmanipulator-x")
DEG = math.pi / 180


def wxyz(rotations: Rotation) -> np.ndarray:
    """scipy (x, y, z, w) -> armctl (w, x, y, z)."""
    return np.roll(rotations.as_quat(), 1, axis=-1)


def make_spec(name: str, rows: list[tuple], tool=(0.1, 0, 0)) -> ArmSpec:
    """An ArmSpec from (name, group, axis, origin, limits [rad]) rows; XM430-W350 servos, ids 1.."""
    return ArmSpec(name=name, tool=np.asarray(tool, float), joints=tuple(
        JointSpec(name=row[0], group=row[1], axis=np.asarray(row[2], float), origin=np.asarray(row[3], float),
                  limits=row[4], max_velocity=3.0, servo=ServoSpec(id=i + 1, model="XM430-W350"))
        for i, row in enumerate(rows)))


def euler(yaw, pitch, roll) -> np.ndarray:
    """armctl-4 shoulder orientation for (yaw, pitch, roll) [deg]: intrinsic Z-Y-X."""
    return wxyz(Rotation.from_euler("ZYX", [yaw, pitch, roll], degrees=True))


@pytest.fixture(scope="module")
def four() -> Arm:
    return Arm.from_config("armctl-4")


# -- round trips ------------------------------------------------------------------------


@pytest.mark.parametrize("name", PRESETS)
def test_ik_reaches_every_reachable_group_orientation(name):
    arm = Arm.from_config(name)
    rng = np.random.default_rng(11)
    angles = rng.uniform(arm.lower, arm.upper, size=(2000, arm.n))
    asked = arm.group_orientations(angles)
    solution = arm.ik(asked, sequence=False, check_limits=False)  # from zeros: any branch
    reached = arm.group_orientations(solution.angles)
    for group in arm.groups:
        gap = rotation.angle_between(asked[group], reached[group])
        np.testing.assert_allclose(solution.residual[group], gap, atol=1e-10)
        regular = ~solution.singular[group]
        assert np.max(gap[regular]) < 1e-10  # ~1e-16 / (distance from lock ≥ 1e-3)
        assert np.all(gap[~regular] <= 2 * GIMBAL_TOLERANCE)
    # from the true configuration as `previous`, the very angles come back
    again = arm.ik(asked, previous=angles, sequence=False)
    np.testing.assert_allclose(again.angles, angles, atol=1e-10)


@pytest.mark.parametrize("name", PRESETS)
def test_world_frame_orientations_round_trip(name):
    arm = Arm.from_config(name)
    angles = np.random.default_rng(12).uniform(arm.lower, arm.upper, size=(300, arm.n))
    world = arm.group_orientations(angles, frame="world")
    solution = arm.ik(world, previous=angles, frame="world", sequence=False)
    np.testing.assert_allclose(solution.angles, angles, atol=1e-10)


SIX = Arm.from_config("armctl-6")


@settings(max_examples=60, deadline=None, derandomize=True)
@given(st.lists(st.floats(0.0, 1.0), min_size=12, max_size=12))
def test_property_ik_undoes_fk_and_position_ik_reaches_fk(fractions):
    # any two in-limit configurations: orientations of one solved from the other, and its tool point
    f = np.array(fractions).reshape(2, 6)
    angles, start = SIX.lower + f * (SIX.upper - SIX.lower)
    asked = SIX.group_orientations(angles)
    solution = SIX.ik(asked, start, check_limits=False)
    reached = SIX.group_orientations(solution.angles)
    for group in asked:
        gap = float(rotation.angle_between(asked[group], reached[group]))
        assert gap == pytest.approx(float(solution.residual[group]), abs=1e-10)
        assert gap < 1e-10 or solution.singular[group]
    point = SIX.fk(angles).tool_position
    assert np.linalg.norm(SIX.fk(SIX.ik_position(point, start)).tool_position - point) <= 1e-9


def general_axes(rng: np.random.Generator, spread: float) -> np.ndarray:
    """Unit a1 ⊥ a2, a2 ⊥ a3 with a1·a3 = cos(spread), in a random frame."""
    frame = Rotation.random(random_state=rng).as_matrix()
    a1, a2 = frame[:, 0], frame[:, 1]
    a3 = math.cos(spread) * a1 + math.sin(spread) * frame[:, 2]
    return np.stack([a1, a2, a3])


@pytest.mark.parametrize("spread", [0.0, 0.4, math.pi / 2, 2.5])
def test_davenport_branches_contain_scipys_angles(spread):
    rng = np.random.default_rng(13)
    axes = general_axes(rng, spread)
    rotations = Rotation.random(500, random_state=rng)
    branches, lock = davenport_branches(wxyz(rotations), axes)
    reference = rotations.as_davenport(axes, "intrinsic")
    gaps = np.max(np.abs(wrap(branches - reference[:, None, :])), axis=-1)  # (500, 2)
    assert np.max(np.min(gaps, axis=1)) < 1e-9
    for branch in range(2):  # both branches produce the rotation
        produced = Rotation.from_davenport(axes, "intrinsic", branches[:, branch])
        assert np.max((produced.inv() * rotations).magnitude()) < 1e-10
    # lock: how far a1 is from ±(R a3), the alignment that couples the outer angles
    beta = np.arccos(np.clip(rotations.apply(axes[2]) @ axes[0], -1, 1))
    np.testing.assert_allclose(lock, np.minimum(beta, math.pi - beta), atol=1e-7)


def test_unsupported_three_joint_axes_are_refused():
    arm = Arm(make_spec("oblique", [("a", "shoulder", [0, 0, 1], [0, 0, 0.1], (-3, 3)),
                                    ("b", "shoulder", [0, 1, 1], [0, 0, 0], (-3, 3)),
                                    ("c", "shoulder", [1, 0, 0], [0, 0, 0], (-3, 3))]))
    with pytest.raises(PlanningError, match=r"group shoulder: the 3-joint IK needs axis1 ⊥ axis2 and axis2 ⊥ axis3"):
        arm.ik({"shoulder": rotation.IDENTITY})


# -- branches, continuity, gimbal lock ---------------------------------------------------


def test_gimbal_lock_path_keeps_yaw_and_steps_like_the_path(four):
    # pitch sweeps through 90° (yaw and roll axes aligned) at yaw 30°, roll 20°: a slerp path
    start, end = euler(30, 80, 20), euler(30, 100, 20)
    t = np.linspace(0.0, 1.0, 201)  # sample 100 is exactly at lock
    path = rotation.slerp(start, end, t)
    solution = four.ik({"shoulder": path}, previous=np.radians([30, 80, 20, 0]))
    angles = solution.angles[:, :3]
    step = np.max(rotation.angle_between(path[1:], path[:-1]))
    assert np.max(np.abs(np.diff(angles, axis=0))) <= step + 1e-9
    np.testing.assert_allclose(angles[:, 0], 30 * DEG, atol=1e-9)
    np.testing.assert_allclose(angles[:, 1], np.radians(np.linspace(80, 100, 201)), atol=1e-9)
    assert solution.singular["shoulder"][100] and solution.singular["shoulder"].sum() < 5
    assert np.max(solution.residual["shoulder"]) < 1e-9


def test_gimbal_lock_with_yaw_and_roll_moving_gives_the_remainder_to_roll(four):
    # yaw and roll change as the path passes the lock: yaw is held there, roll takes the rest
    n = 101
    yaw, pitch, roll = np.linspace(20, 40, n), np.linspace(85, 95, n), np.linspace(-10, 10, n)
    joints = np.radians(np.stack([yaw, pitch, roll], -1))
    path = wxyz(Rotation.from_euler("ZYX", joints))
    solution = four.ik({"shoulder": path}, previous=np.append(joints[0], 0))
    own_step = np.max(np.abs(np.diff(joints, axis=0)))  # the path's own largest joint step
    assert np.max(np.abs(np.diff(solution.angles[:, :3], axis=0))) <= 2 * own_step + 1e-9
    locked = solution.singular["shoulder"]
    assert locked[50]
    np.testing.assert_allclose(solution.angles[~locked, :3], joints[~locked], atol=1e-9)
    assert np.all(solution.residual["shoulder"] <= 2 * GIMBAL_TOLERANCE)


def test_exact_lock_from_far_away_keeps_the_previous_yaw(four):
    solution = four.ik({"shoulder": euler(0, 90, 40)}, previous=np.radians([25, 0, 0, 0]))
    # at pitch 90° the roll axis points down the yaw axis: only yaw - roll counts
    np.testing.assert_allclose(np.degrees(solution.angles), [25, 90, 65, 0], atol=1e-6)
    assert solution.singular["shoulder"] and solution.residual["shoulder"] < 1e-9


def test_a_path_is_unwrapped_across_pi(four):
    yaw = np.radians(np.linspace(170, 190, 41))
    path = wxyz(Rotation.from_euler("ZYX", np.stack([yaw, np.zeros(41), np.zeros(41)], -1)))
    solution = four.ik({"shoulder": path}, previous=np.radians([170, 0, 0, 0]), check_limits=False)
    np.testing.assert_allclose(solution.angles[:, 0], yaw, atol=1e-12)


def test_a_batched_path_equals_solving_sample_by_sample(four):
    rng = np.random.default_rng(14)
    keys = Rotation.from_rotvec(rng.normal(scale=0.4, size=(6, 3)))  # away from lock: one sensible branch
    t = np.linspace(0, 1, 60)
    path = np.concatenate([rotation.slerp(wxyz(keys[i]), wxyz(keys[i + 1]), t) for i in range(5)])
    batch = four.ik({"shoulder": path}, check_limits=False)
    previous = np.zeros(4)
    for k, q in enumerate(path):
        previous = four.ik({"shoulder": q}, previous, check_limits=False).angles
        np.testing.assert_allclose(batch.angles[k], previous, atol=1e-9)


def test_independent_samples_each_start_from_their_previous(four):
    rng = np.random.default_rng(22)
    angles = rng.uniform(0.8 * four.lower, 0.8 * four.upper, size=(40, 4))
    starts = angles + rng.normal(scale=0.1, size=angles.shape)
    asked = four.group_orientations(angles)
    together = four.ik(asked, starts, sequence=False).angles
    alone = np.array([four.ik({g: q[k] for g, q in asked.items()}, starts[k]).angles for k in range(40)])
    np.testing.assert_allclose(together, alone, atol=1e-12)
    np.testing.assert_allclose(together, angles, atol=1e-10)


def test_a_path_never_jumps_to_the_other_branch_to_dodge_a_limit(four):
    # pitch rises past its 110° limit; the twin branch (yaw + 180°) would stay inside, but only
    # by jumping there at the first sample: the path keeps its branch and the limit is reported
    path = rotation.slerp(euler(-60, 100, -60), euler(-60, 115, -60), np.linspace(0, 1, 16))
    with pytest.raises(JointLimitError, match=r"joint shoulder_pitch: 111\.0° is outside"):
        four.ik({"shoulder": path}, previous=np.radians([-60, 100, -60, 0]))


def test_the_branch_within_limits_wins_over_the_nearer_one(four):
    # (-60°, 115°, -60°) has its pitch outside ±110°; the twin (120°, 65°, 120°) is inside
    solution = four.ik({"shoulder": euler(-60, 115, -60)})
    np.testing.assert_allclose(np.degrees(solution.angles[:3]), [120, 65, 120], atol=1e-9)
    near = four.ik({"shoulder": euler(-60, 100, -60)})  # both inside: the nearer to zeros
    np.testing.assert_allclose(np.degrees(near.angles[:3]), [-60, 100, -60], atol=1e-9)


def test_outside_the_limits_names_joint_angle_and_limit(four):
    with pytest.raises(JointLimitError, match=r"^joint shoulder_pitch: 120\.0° is outside its limits "
                                              r"\[-110\.0°, 110\.0°\]$") as caught:
        four.ik({"shoulder": euler(50, 120, 20)})
    assert caught.value.joint == "shoulder_pitch"
    assert caught.value.angle == pytest.approx(120 * DEG)
    assert caught.value.limit == pytest.approx((-110 * DEG, 110 * DEG))
    path = rotation.slerp(euler(50, 100, 20), euler(50, 120, 20), np.linspace(0, 1, 21))
    with pytest.raises(JointLimitError, match=r"joint shoulder_pitch: 111\.0° is outside .* \(sample 11\)"):
        four.ik({"shoulder": path}, previous=np.radians([50, 100, 20, 0]))
    unchecked = four.ik({"shoulder": euler(50, 120, 20)}, check_limits=False)
    assert unchecked.angles[1] == pytest.approx(120 * DEG)


def test_groups_not_given_keep_previous(four):
    previous = np.radians([10, 20, 30, 40])
    solution = four.ik({"elbow": wxyz(Rotation.from_euler("y", 50, degrees=True))}, previous)
    np.testing.assert_allclose(np.degrees(solution.angles), [10, 20, 30, 50], atol=1e-12)
    assert set(solution.residual) == {"elbow"}


def test_bad_ik_requests_are_refused(four):
    with pytest.raises(PlanningError, match="arm armctl-4 has no group 'wrist'; it has: shoulder, elbow"):
        four.ik({"wrist": rotation.IDENTITY})
    with pytest.raises(ShapeError, match=r"every group needs the same shape, got shoulder \(3, 4\), elbow \(4,\)"):
        four.ik({"shoulder": np.tile(rotation.IDENTITY, (3, 1)), "elbow": rotation.IDENTITY})
    with pytest.raises(ShapeError, match=r"previous: expected shape \(\.\.\., 4\)"):
        four.ik({"shoulder": rotation.IDENTITY}, previous=np.zeros(3))


# -- under-actuated groups: residuals against brute force --------------------------------


def test_one_joint_residual_is_the_brute_force_minimum(four):
    asked = wxyz(Rotation.random(5, random_state=np.random.default_rng(15)))
    solution = four.ik({"elbow": asked}, check_limits=False)
    grid = np.linspace(-math.pi, math.pi, 200001)
    candidates = rotation.from_axis_angle(np.array([0, 1.0, 0]), grid)
    for k in range(5):
        gaps = rotation.angle_between(asked[k], candidates)
        best = int(np.argmin(gaps))
        assert solution.residual["elbow"][k] == pytest.approx(gaps[best], abs=1e-8)
        assert abs(wrap(solution.angles[k, 3] - grid[best])) < 1e-4


def test_two_joint_wrist_points_exactly_and_the_residual_is_the_missing_roll():
    arm = Arm.from_config("armctl-6")
    wrist = arm.groups["wrist"]
    asked = wxyz(Rotation.random(6, random_state=np.random.default_rng(16)))
    # six unrelated targets, each solved on its own (not a path): the branch nearest each one
    solution = arm.ik({"wrist": asked}, check_limits=False, sequence=False)
    reached = chain_rotation(wrist.axes, solution.angles[:, 4:])
    target = rotation.rotate(asked, wrist.pointing)
    np.testing.assert_allclose(rotation.rotate(reached, wrist.pointing), target, atol=1e-12)
    # what is left is a roll about the pointing direction, by the residual angle
    axis, angle = rotation.to_axis_angle(rotation.relative(reached, asked, "local"))
    np.testing.assert_allclose(angle, solution.residual["wrist"], atol=1e-12)
    assert np.all(np.abs(np.abs(axis @ wrist.pointing) - 1) < 1e-9)
    # brute force: over a grid of both joints, the configurations pointing within 0.5° of the
    # target leave at least the residual roll (up to the grid's slack)
    g1, g2 = np.meshgrid(np.linspace(-math.pi, math.pi, 721), np.linspace(-math.pi, math.pi, 721))
    grid = chain_rotation(wrist.axes, np.stack([g1.ravel(), g2.ravel()], -1))
    pointing = rotation.rotate(grid, wrist.pointing)
    for k in range(6):
        close = np.arccos(np.clip(pointing @ target[k], -1, 1)) < 0.5 * DEG
        best = np.min(rotation.angle_between(asked[k], grid[close]))
        assert best == pytest.approx(min(solution.residual["wrist"][k], best), abs=1e-12)
        assert solution.residual["wrist"][k] <= best + 1.5 * DEG


def test_two_joint_shoulder_branch_nearest_previous():
    arm = Arm.from_config("openmanipulator-x")
    angles = np.array([0.3, 0.4, 0, 0])
    asked = arm.group_orientations(angles)["shoulder"]
    np.testing.assert_allclose(arm.ik({"shoulder": asked}, angles).angles, angles, atol=1e-12)
    # pointing straight up the yaw axis, the yaw only rolls the link: it comes from the orientation
    up = arm.groups["shoulder"].pointing
    tilt = -math.atan2(up[0], up[2])  # the pitch that stands the link straight up
    solution = arm.ik({"shoulder": chain_rotation(arm.groups["shoulder"].axes, np.array([1.0, tilt]))},
                      np.array([0.2, 0, 0, 0]))
    assert solution.singular["shoulder"]
    np.testing.assert_allclose(solution.angles[:2], [1.0, tilt], atol=1e-9)
    assert solution.residual["shoulder"] < 1e-12


def test_a_two_joint_group_can_be_given_just_its_direction():
    arm = Arm.from_config("armctl-6")
    wrist = arm.groups["wrist"]
    rng = np.random.default_rng(21)
    directions = rng.normal(size=(500, 3))
    directions /= np.linalg.norm(directions, axis=-1, keepdims=True)
    solution = arm.ik({"wrist": directions}, sequence=False, check_limits=False)
    reached = rotation.rotate(chain_rotation(wrist.axes, solution.angles[:, 4:]), wrist.pointing)
    np.testing.assert_allclose(reached[~solution.singular["wrist"]], directions[~solution.singular["wrist"]],
                               atol=1e-12)
    assert np.max(solution.residual["wrist"]) <= 2 * GIMBAL_TOLERANCE
    # a great-circle path of directions: continuity chooses the branch, no jumps
    t = np.linspace(0, 1, 400)[:, None]
    a, b = np.array([0.0, 0.6, -0.8]), np.array([0.6, -0.8, 0.0])
    omega = math.acos(a @ b)
    path = (np.sin((1 - t) * omega) * a + np.sin(t * omega) * b) / math.sin(omega)
    solved = arm.ik({"wrist": path}, check_limits=False).angles[:, 4:]
    assert np.max(np.abs(np.diff(solved, axis=0))) < 0.05
    np.testing.assert_allclose(rotation.rotate(chain_rotation(wrist.axes, solved), wrist.pointing), path,
                               atol=1e-12)


# -- position IK -------------------------------------------------------------------------


def elbow_is_up(arm: Arm, angles: np.ndarray) -> np.ndarray:
    """Whether the elbow joint lies above the line from the pitch joint to the wrist joint."""
    links = arm.fk(angles).link_positions
    line = links[..., 3, :] - links[..., 1, :]
    elbow = links[..., 2, :] - links[..., 1, :]
    line = line / np.linalg.norm(line, axis=-1, keepdims=True)
    return (elbow - np.sum(elbow * line, -1, keepdims=True) * line)[..., 2] > 0


@pytest.mark.parametrize("name", PRESETS)
def test_ik_position_reaches_every_reachable_point(name):
    arm = Arm.from_config(name)
    angles = np.random.default_rng(17).uniform(arm.lower, arm.upper, size=(1000, arm.n))
    points = arm.fk(angles).tool_position
    if name == "openmanipulator-x":
        up = elbow_is_up(arm, angles)
        solved = np.empty_like(angles)
        for elbow, chosen in (("up", up), ("down", ~up)):
            solved[chosen] = arm.ik_position(points[chosen], angles[chosen], elbow=elbow)
    else:
        solved = arm.ik_position(points, angles)
    assert np.max(np.linalg.norm(arm.fk(solved).tool_position - points, axis=-1)) <= 1e-9


@pytest.mark.parametrize("name", PRESETS)
def test_ik_position_from_a_random_start_searches_the_redundancy(name):
    # swivel / tool pitch / elbow (and armctl-6's wrist pitch) left free: the default from the
    # start may pass a limit or miss, the search then finds a solution within the limits
    arm = Arm.from_config(name)
    rng = np.random.default_rng(20)
    angles = rng.uniform(arm.lower, arm.upper, size=(300, arm.n))
    starts = rng.uniform(arm.lower, arm.upper, size=(300, arm.n))
    points = arm.fk(angles).tool_position
    solved = arm.ik_position(points, starts)
    assert np.max(np.linalg.norm(arm.fk(solved).tool_position - points, axis=-1)) <= 1e-9
    assert np.all((solved >= arm.lower) & (solved <= arm.upper))


def _best_over_a_fine_grid(arm: Arm, point, previous, count: int = 720) -> float:
    """The least squared distance from `previous` of any solution within the limits, over `count`
    tool pitches (planar) or swivels (spherical) and both elbow sides: the layout kernel's closed
    form at each fixed value (the entry `ik_position` uses, without its search or errors)."""
    layout = position_layout(arm)
    values = np.linspace(-np.pi, np.pi, count, endpoint=False)
    points, starts = np.repeat(point[None], count, 0), np.repeat(previous[None], count, 0)
    best = np.inf
    for side in (UP_ONLY, DOWN_ONLY):
        request = PositionRequest(points, starts, True, True, values, side, False)
        if layout.kind == "planar":
            solution = planar_ik.solve_points(arm._geometry, layout.zero, request)
        else:
            solution = spherical_ik.solve_points(arm._geometry, layout.centre, layout.zero, layout.elbow, request)
        angles, reached = solution.angles, solution.reached
        valid = reached & np.all((angles >= arm.lower) & (angles <= arm.upper), axis=-1)
        if valid.any():
            best = min(best, float(np.min(np.sum((angles[valid] - previous) ** 2, axis=-1))))
    return best


def _default_is_valid(arm: Arm, point, previous) -> bool:
    """Whether the default free parameter (the tool pitch or the elbow swivel of `previous`) gives a
    solution within the limits, so that `ik_position` does not search."""
    if position_layout(arm).kind == "planar":
        parameters = {"tool_pitch": previous[1:].sum(), "elbow": None}
    else:
        centre = position_layout(arm).centre
        line = (point - centre) / np.linalg.norm(point - centre)
        up = np.array([0, 0, 1.0]) - line[2] * line
        up /= np.linalg.norm(up)
        elbow = arm.fk(previous).link_positions[3] - centre
        parameters = {"swivel": math.atan2(np.cross(line, up) @ elbow, up @ elbow), "elbow": "up"}
    try:
        arm.ik_position(point, previous, **parameters)
    except (JointLimitError, UnreachableError):
        return False
    return True


@pytest.mark.parametrize("name", ["armctl-4", "openmanipulator-x"])
def test_ik_position_search_comes_within_reach_of_the_nearest_solution(name):
    # Where the default fails, the search (a coarse grid, refined around its best) against the best
    # of 720 values: 70 % of answers within 0.01 rad² of it, the median within 1e-3 rad² (the
    # unrefined grid search before it: 39 % and 0.023 on armctl-4, 62 % and 0.005 on the other).
    # (It is not a global search: a window narrower than the grid next to `previous` can be missed.)
    arm = Arm.from_config(name)
    rng = np.random.default_rng(3)
    points = arm.fk(rng.uniform(arm.lower, arm.upper, size=(300, arm.n))).tool_position
    starts = rng.uniform(arm.lower, arm.upper, size=(300, arm.n))
    excess = []
    for point, start in zip(points, starts):
        if _default_is_valid(arm, point, start):
            continue
        answer = np.sum((arm.ik_position(point, start) - start) ** 2)
        excess.append(answer - _best_over_a_fine_grid(arm, point, start))
    excess = np.array(excess)
    assert len(excess) >= 10
    # (near a limit the search, refining towards it, can come nearer than the fine grid)
    assert np.median(excess) <= 1e-3
    assert np.mean(excess <= 1e-2) >= 0.7


def test_ik_position_from_rest_with_swivel_zero_keeps_the_elbow_up(four):
    rng = np.random.default_rng(18)
    angles = rng.uniform([-1, -0.5, -1, 0.3], [1, 0.5, 1, 1.5], size=(200, 4))
    points = four.fk(angles).tool_position
    solved = four.ik_position(points)
    pose = four.fk(solved)
    assert np.max(np.linalg.norm(pose.tool_position - points, axis=-1)) <= 1e-9
    centre = np.array([0, 0, 0.12])
    line = (points - centre) / np.linalg.norm(points - centre, axis=-1, keepdims=True)
    elbow = pose.link_positions[:, 3] - centre
    across = elbow - np.sum(elbow * line, -1, keepdims=True) * line
    up = np.array([0, 0, 1.0]) - line[:, 2:] * line
    cosine = np.sum(across * up, -1) / np.linalg.norm(across, axis=-1) / np.linalg.norm(up, axis=-1)
    np.testing.assert_allclose(cosine, 1.0, atol=1e-9)  # ψ = 0: in the vertical plane, above the line


@pytest.mark.parametrize("swivel", [-1.0, 0.5, 2.0])
def test_ik_position_swivel_turns_the_elbow_about_the_line(four, swivel):
    point = np.array([0.2, 0.1, 0.05])
    centre = np.array([0, 0, 0.12])
    line = (point - centre) / np.linalg.norm(point - centre)
    up = np.array([0, 0, 1.0]) - line[2] * line
    up /= np.linalg.norm(up)
    solved = four.ik_position(point, swivel=swivel, previous=np.zeros(4))
    pose = four.fk(solved)
    assert np.linalg.norm(pose.tool_position - point) <= 1e-9
    elbow = pose.link_positions[3] - centre
    psi = math.atan2(np.cross(line, up) @ elbow, up @ elbow)
    assert psi == pytest.approx(swivel, abs=1e-9)


def test_ik_position_wrist_target_puts_the_wrist_centre_there():
    arm = Arm.from_config("armctl-6")
    angles = np.random.default_rng(19).uniform(arm.lower, arm.upper, size=(300, arm.n))
    centres = arm.fk(angles).link_positions[:, 4]
    solved = arm.ik_position(centres, angles, target="wrist")
    assert np.max(np.linalg.norm(arm.fk(solved).link_positions[:, 4] - centres, axis=-1)) <= 1e-9
    np.testing.assert_allclose(solved[:, 4:], angles[:, 4:])  # the wrist keeps its angles


def test_ik_position_tool_pitch_sets_the_tool_link_of_the_planar_arm():
    arm = Arm.from_config("openmanipulator-x")
    point = np.array([0.2, 0.05, 0.1])
    for pitch in (0.0, 0.4, 0.8):
        solved = arm.ik_position(point, tool_pitch=pitch)
        assert np.linalg.norm(arm.fk(solved).tool_position - point) <= 1e-9
        assert np.sum(solved[1:]) == pytest.approx(pitch, abs=1e-12)
        assert elbow_is_up(arm, solved)


def test_planar_position_ik_keeps_the_elbow_side_of_previous():
    arm = Arm.from_config("openmanipulator-x")
    angles = np.random.default_rng(23).uniform(0.6 * arm.lower, 0.6 * arm.upper, size=(200, arm.n))
    points = arm.fk(angles).tool_position
    nearby = angles + np.array([0.02, 0, 0, 0])  # elbow free; the tool pitch (sum of pitches) as before
    solved = arm.ik_position(points, nearby)
    np.testing.assert_array_equal(elbow_is_up(arm, solved), elbow_is_up(arm, angles))
    np.testing.assert_allclose(solved, angles, atol=1e-9)


@pytest.mark.parametrize("point, distance", [([0.5, 0.0, 0.12], 0.16), ([0.0, 0.01, 0.12], 0.01),
                                             ([0.0, 0.3, 0.52], 0.5 - 0.34)])
def test_unreachable_points_raise_with_the_distance(four, point, distance):
    with pytest.raises(UnreachableError, match=r"arm armctl-4: point .* is \d+\.\d{3} mm "
                                               r"(closer than the arm can fold|farther than the arm reaches)") as caught:
        four.ik_position(point)
    assert caught.value.distance == pytest.approx(distance, abs=1e-12)


def test_unreachable_with_a_free_wrist_counts_from_the_longest_arm():
    arm = Arm.from_config("armctl-6")  # fully stretched: 0.18 + 0.12 + 0.03 + 0.08 = 0.41 m
    with pytest.raises(UnreachableError, match="farther than the arm reaches") as caught:
        arm.ik_position([0.0, 0.5, 0.12], np.radians([0, 0, 0, 0, 60, 0]))
    assert caught.value.distance == pytest.approx(0.5 - 0.41, abs=1e-12)


def test_ik_position_refuses_layouts_it_cannot_solve(four):
    with pytest.raises(PlanningError, match="arm armctl-4 has no joint after its elbow, so no wrist centre"):
        four.ik_position([0.2, 0, 0.1], target="wrist")
    skewed = Arm(make_spec("skewed", [("a", "shoulder", [0, 0, 1], [0, 0, 0.1], (-3, 3)),
                                      ("b", "shoulder", [0, 1, 0], [0.02, 0, 0], (-3, 3)),
                                      ("c", "shoulder", [1, 0, 0], [0, 0.01, 0], (-3, 3)),
                                      ("d", "elbow", [0, 1, 0], [0.1, 0, 0], (-3, 3))]))
    with pytest.raises(PlanningError, match="position IK needs the shoulder axes to meet at one point"):
        skewed.ik_position([0.1, 0, 0.1])


def test_a_path_of_orientations_for_a_two_joint_group_keeps_its_branch():
    # Slerps between orientations the shoulder cannot reach (they roll): along a path the branch
    # must stay continuous, even where the other branch would miss the asked roll by less.
    arm = Arm.from_config("openmanipulator-x")
    keys = np.zeros((5, arm.n))  # leaning forward 35-50°, away from the yaw axis (yaw's singularity)
    keys[:, 0], keys[:, 1] = [-1.0, -0.3, 0.5, 1.0, 0.2], [0.45, 0.65, 0.55, 0.7, 0.5]
    frames = arm.group_orientations(keys)["shoulder"]
    # rolled about the pointing by 1.2 .. 2.1 rad: past a quarter turn the other branch (yaw + π)
    # is the nearer one to the asked orientation, so a per-sample choice would jump there
    roll = np.array([1.2, 1.4, 1.7, 1.9, 2.1])
    rolled = rotation.qmul(frames, rotation.from_axis_angle(arm.groups["shoulder"].pointing, roll))
    t = np.linspace(0, 1, 400)
    path = np.concatenate([rotation.slerp(rolled[i], rolled[i + 1], t) for i in range(4)])
    solution = arm.ik({"shoulder": path}, keys[0], check_limits=False)
    steps = np.abs(np.diff(solution.angles[:, :2], axis=0))
    assert steps.max() < 0.05  # [rad] no jump between neighbouring samples
    pointed = rotation.rotate(chain_rotation(arm.groups["shoulder"].axes, solution.angles[:, :2]),
                              arm.groups["shoulder"].pointing)
    np.testing.assert_allclose(pointed, rotation.rotate(path, arm.groups["shoulder"].pointing), atol=1e-9)
