"""Closed-form orientation IK of one joint group: 3-joint Davenport, 2-joint pointing, 1-joint twist.

A group of k joints with unit axes ``axes`` (k, 3), given in the group's parent link frame at
zero angles (link frames are unrotated there), produces the rotation
``q = q(a1, θ1)·q(a2, θ2)·q(a3, θ3)`` (chain order; quaternions w x y z). Per sample the
solvers give every solution branch with angles wrapped to (-π, π]; `solve_group` solves
whole paths, choosing and unwrapping a branch with `armctl.kinematics.branch_choice`. Compiled kernels.

- 3 joints (`davenport`): any orientation, two branches. Supported axes: a1 ⊥ a2 and
  a2 ⊥ a3 (a1 and a3 at any angle λ, including λ = 0: proper Euler, λ = 90°: Tait–Bryan).
  Gimbal lock: a1 parallel to the rotated a3 (the middle angle at φ or φ + π).
- 2 joints (`pointing`): the rotated link direction ``pointing`` is matched (Paden–Kahan
  subproblem 2); the roll about it that the joints cannot make is the residual. Singular
  when the target direction lies along a1 (the first angle is then free).
- 1 joint (`twist`): the swing–twist decomposition about the axis; the swing is the residual.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from armctl.kinematics.branch_choice import choose, hold_first, outside_limits, relabel, unwrap
from armctl.kinematics.chain import ArmGeometry
from armctl.kinematics.compiled import kernel
from armctl.errors import PlanningError
from armctl.kinematics.scalar_ops import (angle_about, axis_angle, chain, combine, conj, cross, dot, finite, length, qmul,
                               quat_angle, rotate, row3, unit3, unit4, vec3, wrap)

PERPENDICULAR_TOLERANCE = 1e-9  # |cos| between axes that counts as perpendicular
PARALLEL_TOLERANCE = 1e-9  # |sin| between axes that counts as parallel


# -- which groups the closed forms solve (checked once, when an Arm is built) ---------------

def check_davenport_axes(group: str, axes: np.ndarray) -> None:
    """PlanningError unless a1 ⊥ a2 and a2 ⊥ a3, the axes `davenport` solves."""
    a1, a2, a3 = axes
    if abs(a1 @ a2) > PERPENDICULAR_TOLERANCE or abs(a2 @ a3) > PERPENDICULAR_TOLERANCE:
        raise PlanningError(
            f"group {group}: the 3-joint IK needs axis1 ⊥ axis2 and axis2 ⊥ axis3, got axes "
            f"{np.round(axes, 6).tolist()} (cosines {a1 @ a2:.3g}, {a2 @ a3:.3g})")


def check_pointing(group: str, axes: np.ndarray, pointing: np.ndarray) -> None:
    """PlanningError unless the two axes are not parallel and `pointing` is not along axis 2."""
    a1, a2 = axes
    if np.linalg.norm(np.cross(a1, a2)) < PARALLEL_TOLERANCE:
        raise PlanningError(f"group {group}: the 2-joint IK needs non-parallel axes, got "
                            f"{np.round(axes, 6).tolist()}")
    if np.linalg.norm(np.cross(a2, pointing)) < PARALLEL_TOLERANCE:
        raise PlanningError(f"group {group}: its pointing direction {np.round(pointing, 6).tolist()} "
                            "lies along its second axis, so the joints cannot turn it")


def default_pointing(axes: np.ndarray, link: np.ndarray) -> np.ndarray:
    """A 2-joint group's pointing (3,): the link direction `link` without its part along axis 2.

    When the link runs along axis 2 (a pitch–roll wrist whose tool lies on the roll axis),
    axis1 × axis2 is used instead, the direction both joints turn.
    """
    a2 = axes[1]
    sideways = link - (link @ a2) * a2
    if np.linalg.norm(sideways) < PARALLEL_TOLERANCE * max(1.0, np.linalg.norm(link)):
        sideways = np.cross(axes[0], a2)
    return sideways / np.linalg.norm(sideways)


# -- one sample --------------------------------------------------------------------------------

@kernel
def davenport(q, a1, a2, a3):
    """Both Davenport angle triples (θ1, θ2, θ3) of unit q for axes a1 ⊥ a2 ⊥ a3, and the
    distance [rad] of the middle angle from gimbal lock (where θ1 and θ3 are not separable:
    hold θ1 and use `third_angle`).

    With t = R a3 and u = Rᵀ a1: a1·t = cos(θ2 - φ) gives θ2 (φ from a1·(a2×a3), a1·a3); θ1 turns
    R2 a3 = c a3 + s (a2×a3) into t about a1, θ3 turns u into R2ᵀ a1 = c a1 + s (a1×a2) about a3
    (Paden–Kahan subproblem 1 twice).
    """
    n3, m1 = cross(a2, a3), cross(a1, a2)
    phi = math.atan2(dot(a1, n3), dot(a1, a3))
    t, u = rotate(q, a3), rotate(conj(q), a1)
    along, across_ = dot(a1, t), length(cross(a1, t))
    beta = math.atan2(across_, along)  # the angle between a1 and t, accurate near 0 and π
    # cos and sin of θ2 = φ ± β by the sum formulas: cos β, sin β are a1·t and |a1 × t| scaled
    r = math.hypot(along, across_)
    cb, sb, cp, sp = along / r, across_ / r, math.cos(phi), math.sin(phi)
    basis = (a1, a3, n3, m1)
    return (_davenport_branch(phi + beta, cp * cb - sp * sb, sp * cb + cp * sb, basis, t, u),
            _davenport_branch(phi - beta, cp * cb + sp * sb, sp * cb - cp * sb, basis, t, u),
            min(beta, math.pi - beta))


@kernel
def _davenport_branch(theta2, c, s, basis, t, u):
    """One branch (θ1, θ2, θ3) for the middle angle θ2 with c, s = cos θ2, sin θ2, of `davenport`'s
    basis (a1, a3, a2 × a3, a1 × a2), t and u."""
    a1, a3, n3, m1 = basis
    return angle_about(a1, combine(c, a3, s, n3), t), wrap(theta2), angle_about(a3, u, combine(c, a1, s, m1))


@kernel
def third_angle(q, a1, a2, a3, theta1, theta2):
    """θ3 [rad] nearest q once θ1, θ2 are fixed: the twist of (q1 q2)⁻¹ q about a3."""
    first_two = qmul(axis_angle(a1, theta1), axis_angle(a2, theta2))
    return twist(qmul(conj(first_two), q), a3)[0]


@kernel
def pointing(t, a1, a2, d):
    """Both (θ1, θ2) that turn the unit link direction d to the unit target direction t
    (Paden–Kahan 2), and the angle [rad] between t and the first axis or its opposite (θ1 is
    free there). A target the axes cannot reach exactly (only when they are not perpendicular)
    gets the nearest reachable direction.

    The intermediate direction z = R(a2, θ2) d = α a1 + β a2 ± γ (a1×a2) keeps a1·z = a1·t and
    a2·z = a2·d; θ2 turns d into z about a2, θ1 turns z into t about a1.
    """
    k, along2, t1 = dot(a1, a2), dot(a2, d), dot(a1, t)
    normal = cross(a1, a2)
    alpha = (t1 - k * along2) / (1.0 - k * k)
    beta = (along2 - k * t1) / (1.0 - k * k)
    sine = length(cross(a1, t))  # |z|² = 1 gives γ², written with |a1 × t|² = 1 - (a1·t)²: exact near lock
    gamma = math.sqrt(max(sine * sine / (1.0 - k * k) - beta * beta, 0.0))
    middle = combine(alpha, a1, beta, a2)
    first, second = combine(1.0, middle, gamma, normal), combine(1.0, middle, -gamma, normal)
    return ((angle_about(a1, first, t), angle_about(a2, d, first)),
            (angle_about(a1, second, t), angle_about(a2, d, second)), math.atan2(sine, abs(t1)))


@kernel
def first_of_pair(q, a1, a2, theta2):
    """θ1 [rad] nearest q once θ2 is fixed: the twist of q q(a2, θ2)⁻¹ about a1."""
    return twist(qmul(q, conj(axis_angle(a2, theta2))), a1)[0]


@kernel
def twist(q, axis):
    """Swing–twist about the unit axis: the twist angle in (-π, π] and the swing angle [rad].

    The twist q(axis, θ) is the rotation about the axis nearest to q; the swing angle is the
    angle between q and it (the part no rotation about the axis can produce).
    """
    v = (q[1], q[2], q[3])
    along = dot(v, axis)
    sideways = length(combine(1.0, v, -along, axis))
    return wrap(2.0 * math.atan2(along, q[0])), 2.0 * math.atan2(sideways, math.hypot(q[0], along))


# -- a whole group, over paths -----------------------------------------------------------------

NOT_GIVEN, ORIENTATION, DIRECTION = 0, 1, 2  # what a group's target is


class GroupProblem(NamedTuple):
    """One joint group to solve: its joints, and how its targets read."""

    first: int  # chain index of the group's first joint
    axes: np.ndarray  # (k, 3) unit joint axes in the group's parent link frame at zero angles
    link: np.ndarray  # (3,) the unit link direction a 2-joint group points (others: unused)
    lower: np.ndarray  # (k,) [rad] its joints' limits
    upper: np.ndarray  # (k,) [rad]
    directions: bool  # 2 joints: the targets are directions of the link (else rotations)
    tolerance: float  # [rad] this near a singularity the first angle is held


class GroupSolution(NamedTuple):
    """What `solve_group` gives for M paths of N samples."""

    angles: np.ndarray  # (M, N, k) [rad]
    residual: np.ndarray  # (M, N) [rad] asked vs reached: the roll (2 joints), swing (1), held samples
    singular: np.ndarray  # (M, N) bool: the first angle was held
    usable: bool  # every target could be normalised (else nothing is solved)
    held: int  # how many samples were singular
    within: bool  # every angle within the limits


@kernel
def solve_group(group, targets, previous):
    """Joint angles of a `GroupProblem`: M paths of N samples each continuing from previous
    (M, n)[:, first:first + k], chosen within the group's limits; a `GroupSolution`.

    targets (M, N, 4): rotations in the group's parent link frame, any length (normalised here);
    with `directions` (S2): directions of the link in [..., :3] instead, where both branches
    point it (residual = asked vs reached direction). Given orientations, an S2 path keeps its
    branch (residual: the roll it cannot make) and a lone S2 sample takes the branch nearest
    the orientation. Within `tolerance` [rad] of a singularity the first angle is held.
    """
    axes, first, pointing_only = group.axes, group.first, group.directions
    rows, samples, k = targets.shape[0], targets.shape[1], axes.shape[0]
    path = samples > 1
    labels = 1 if k == 1 or (k == 2 and not pointing_only and not path) else 2
    a1, a2, a3, d = row3(axes, 0), row3(axes, min(1, k - 1)), row3(axes, k - 1), vec3(group.link)
    low, high = group.lower, group.upper
    angles = np.empty((rows, samples, k))
    residual = np.zeros((rows, samples))
    singular = np.empty((rows, samples), np.bool_)
    unit_targets = np.empty((samples, 4))
    candidates = np.empty((samples, labels, k))
    held, within = 0, True
    for m in range(rows):
        start = previous[m, first:first + k]
        for n in range(samples):
            if pointing_only:
                t, valid = unit3((targets[m, n, 0], targets[m, n, 1], targets[m, n, 2]))
                qn = (0.0, t[0], t[1], t[2])  # only the direction is kept
            else:
                qn, valid = unit4((targets[m, n, 0], targets[m, n, 1], targets[m, n, 2], targets[m, n, 3]))
            if not valid:
                return GroupSolution(angles, residual, singular, False, 0, False)
            unit_targets[n, 0], unit_targets[n, 1], unit_targets[n, 2], unit_targets[n, 3] = qn
            lock = np.inf
            if k == 1:
                candidates[n, 0, 0], residual[m, n] = twist(qn, a1)
            elif k == 2:
                t = (qn[1], qn[2], qn[3]) if pointing_only else rotate(qn, d)
                branch1, branch2, lock = pointing(t, a1, a2, d)
                if labels == 2:
                    candidates[n, 0, 0], candidates[n, 0, 1] = branch1
                    candidates[n, 1, 0], candidates[n, 1, 1] = branch2
                else:  # one sample: the branch nearest the asked orientation
                    gap1 = quat_angle(qn, qmul(axis_angle(a1, branch1[0]), axis_angle(a2, branch1[1])))
                    gap2 = quat_angle(qn, qmul(axis_angle(a1, branch2[0]), axis_angle(a2, branch2[1])))
                    candidates[n, 0, 0], candidates[n, 0, 1] = branch1 if gap1 <= gap2 else branch2
                    residual[m, n] = min(gap1, gap2)
            else:
                triple1, triple2, lock = davenport(qn, a1, a2, a3)
                candidates[n, 0, 0], candidates[n, 0, 1], candidates[n, 0, 2] = triple1
                candidates[n, 1, 0], candidates[n, 1, 1], candidates[n, 1, 2] = triple2
            singular[m, n] = lock < group.tolerance
        if labels == 2 and path:
            relabel(candidates, singular[m])
        if singular[m].any():
            hold_first(candidates, singular[m], start[0])
            for n in range(samples):  # the first angle held: the dependent one takes the rest
                if singular[m, n] and not pointing_only:
                    qn = (unit_targets[n, 0], unit_targets[n, 1], unit_targets[n, 2], unit_targets[n, 3])
                    for b in range(labels):
                        if k == 3:
                            candidates[n, b, 2] = third_angle(qn, a1, a2, a3, candidates[n, b, 0],
                                                              candidates[n, b, 1])
                        elif k == 2:  # along axis 1 it only rolls: from q
                            candidates[n, b, 0] = first_of_pair(qn, a1, a2, candidates[n, b, 1])
        unwrap(candidates, start, low, high)
        angles[m] = candidates[:, choose(candidates, start, low, high)]
        for n in range(samples):
            held += singular[m, n]
            within = within and not outside_limits(angles[m, n], low, high)
            qn = (unit_targets[n, 0], unit_targets[n, 1], unit_targets[n, 2], unit_targets[n, 3])
            if pointing_only:  # exact for perpendicular axes; measured, for any axes
                asked, reached = (qn[1], qn[2], qn[3]), rotate(chain(axes, angles[m, n], 0, k), d)
                residual[m, n] = math.atan2(length(cross(asked, reached)), dot(asked, reached))
            elif (k == 2 and path) or singular[m, n]:  # the roll a path cannot make; what held samples reach
                residual[m, n] = quat_angle(qn, chain(axes, angles[m, n], 0, k))
    return GroupSolution(angles, residual, singular, True, held, within)


class GroupTable(NamedTuple):
    """An arm's joint groups in chain order, as `solve_arm` reads them (built once per Arm)."""

    firsts: np.ndarray  # (G,) int64 chain index of each group's first joint
    sizes: np.ndarray  # (G,) int64 its number of joints: 1, 2 or 3
    links: np.ndarray  # (G, 3) the unit link direction a 2-joint group points (others: unused)


class OrientationRequest(NamedTuple):
    """What `solve_arm` is asked: M paths of N samples of each group's target."""

    kinds: np.ndarray  # (G,) int64 NOT_GIVEN (the group's joints keep `previous`), ORIENTATION or DIRECTION
    targets: np.ndarray  # (G, M, N, 4) rotations, or for DIRECTION directions in [..., :3]; any length
    previous: np.ndarray  # (M, n) [rad] the configuration before each path's first sample
    world: bool  # the targets are in the world frame (turned into the parent link's here, in place)
    tolerance: float  # [rad] this near a singularity a group's first angle is held


class ArmSolution(NamedTuple):
    """What `solve_arm` gives; the angles are whole only when `previous_finite` and no group is
    `unusable`."""

    angles: np.ndarray  # (M, N, n) [rad], every joint (groups not given: `previous`)
    residual: np.ndarray  # (G, M, N) [rad] asked vs reached (see `GroupSolution`)
    singular: np.ndarray  # (G, M, N) bool: the group's first angle was held
    held: np.ndarray  # (G,) int64 how many samples of each group were singular
    within: bool  # every angle of the groups given within the limits
    previous_finite: bool  # `previous` holds no NaN or infinity (else nothing is solved)
    unusable: int  # the first group whose target is zero or not finite (the rest unsolved); -1: none


@kernel
def _into_parent_frame(axes, angles, first, targets, direction):
    """Targets (M, N, 4) of a group whose first joint is `first`, turned in place from the world
    frame into its parent link's, whose orientation comes from angles (M, N, n) [rad] of the
    joints before (the source paper's local relative rotation q_parent⁻¹ q); directions in
    [..., :3] where `direction`."""
    for m in range(targets.shape[0]):
        for s in range(targets.shape[1]):
            parent, target = conj(chain(axes, angles[m, s], 0, first)), targets[m, s]
            if direction:
                target[0], target[1], target[2] = rotate(parent, (target[0], target[1], target[2]))
            else:
                target[0], target[1], target[2], target[3] = qmul(parent, (target[0], target[1], target[2],
                                                                            target[3]))


def solve_arm(arm: ArmGeometry, groups: GroupTable, request: OrientationRequest) -> ArmSolution:
    """Every group of an arm (its geometry, its `GroupTable`) in chain order, for an
    `OrientationRequest`; an `ArmSolution`.

    Groups are solved in chain order, so that with `world` targets each group's parent link
    orientation comes from the groups before, sample by sample. M paths of N samples continue
    from previous (M, n); see `solve_group`.
    """
    return ArmSolution(*_solve_arm_fields(tuple(arm), tuple(groups), tuple(request)))


@kernel
def _solve_arm_fields(arm, groups, request):
    """`_solve_arm` on and to plain tuples (see `compiled`: entry kernels)."""
    return _solve_arm(ArmGeometry(*arm), GroupTable(*groups), OrientationRequest(*request))[:]


@kernel
def _solve_arm(arm, groups, request):
    kinds, targets, previous = request.kinds, request.targets, request.previous
    count, rows, samples, n = groups.firsts.shape[0], targets.shape[1], targets.shape[2], arm.axes.shape[0]
    angles = np.empty((rows, samples, n))
    residual, singular = np.zeros((count, rows, samples)), np.zeros((count, rows, samples), np.bool_)
    held, within = np.zeros(count, np.int64), True
    for m in range(rows):
        if not finite(previous[m]):
            return ArmSolution(angles, residual, singular, held, False, False, -1)
        for s in range(samples):
            angles[m, s] = previous[m]
    for g in range(count):
        if kinds[g] == NOT_GIVEN:
            continue
        first, k, direction = groups.firsts[g], groups.sizes[g], kinds[g] == DIRECTION
        if request.world and first > 0:
            _into_parent_frame(arm.axes, angles, first, targets[g], direction)
        joints = slice(first, first + k)
        group = GroupProblem(first, arm.axes[joints], groups.links[g], arm.lower[joints], arm.upper[joints],
                             direction, request.tolerance)
        solved = solve_group(group, targets[g], previous)
        if not solved.usable:
            return ArmSolution(angles, residual, singular, held, False, True, g)
        angles[:, :, joints] = solved.angles
        residual[g], singular[g], held[g] = solved.residual, solved.singular, solved.held
        within = within and solved.within
    return ArmSolution(angles, residual, singular, held, within, True, -1)


@kernel
def _davenport_samples(q, axes):
    branches, lock = np.empty((q.shape[0], 2, 3)), np.empty(q.shape[0])
    a1, a2, a3 = row3(axes, 0), row3(axes, 1), row3(axes, 2)
    for i in range(q.shape[0]):
        first, second, lock[i] = davenport((q[i, 0], q[i, 1], q[i, 2], q[i, 3]), a1, a2, a3)
        branches[i, 0, 0], branches[i, 0, 1], branches[i, 0, 2] = first
        branches[i, 1, 0], branches[i, 1, 1], branches[i, 1, 2] = second
    return branches, lock


def davenport_branches(q: np.ndarray, axes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """`davenport` over unit quaternions q (..., 4): branches (..., 2, 3) [rad], lock (...) [rad]."""
    q = np.asarray(q, dtype=float)
    branches, lock = _davenport_samples(np.ascontiguousarray(q.reshape(-1, 4)), np.asarray(axes, dtype=float))
    return branches.reshape(q.shape[:-1] + (2, 3)), lock.reshape(q.shape[:-1])
