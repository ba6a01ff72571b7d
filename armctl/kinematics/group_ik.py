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

import numpy as np

from armctl.kinematics.branch_choice import choose, hold_first, outside_limits, relabel, unwrap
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
    return (_davenport_branch(phi + beta, cp * cb - sp * sb, sp * cb + cp * sb, a1, a3, n3, m1, t, u),
            _davenport_branch(phi - beta, cp * cb + sp * sb, sp * cb - cp * sb, a1, a3, n3, m1, t, u),
            min(beta, math.pi - beta))


@kernel
def _davenport_branch(theta2, c, s, a1, a3, n3, m1, t, u):
    """One branch (θ1, θ2, θ3) for the middle angle θ2 with c, s = cos θ2, sin θ2."""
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

ORIENTATION, DIRECTION = 1, 2  # what a group's target is (0: none given)
PREVIOUS_NOT_FINITE = -2  # `solve_arm`'s bad group when `previous` holds a NaN or infinity


@kernel
def solve_group(axes, link, targets, previous, first, lower, upper, tolerance, pointing_only):
    """Joint angles (M, N, k) [rad], residual (M, N) [rad] and singular flags (M, N) of a group
    with axes (k, 3), M paths of N samples each continuing from previous (M, n)[:, first:first + k]
    within [lower, upper] (n,)[first:first + k]; whether every target was usable (False, unsolved:
    zero or not finite), how many samples were singular and whether all angles are within limits.

    targets (M, N, 4): rotations in the group's parent link frame, any length (normalised here);
    `pointing_only` (S2): directions of the link `link` (3,) in [..., :3] instead, where both
    branches point it (residual = asked vs reached direction). Given orientations, an S2 path
    keeps its branch (residual: the roll it cannot make) and a lone S2 sample takes the branch
    nearest the orientation. Within `tolerance` [rad] of a singularity the first angle is held.
    """
    rows, samples, k = targets.shape[0], targets.shape[1], axes.shape[0]
    path = samples > 1
    labels = 1 if k == 1 or (k == 2 and not pointing_only and not path) else 2
    a1, a2, a3, d = row3(axes, 0), row3(axes, min(1, k - 1)), row3(axes, k - 1), vec3(link)
    low, high = lower[first:first + k], upper[first:first + k]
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
                return angles, residual, singular, False, 0, False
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
            singular[m, n] = lock < tolerance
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
    return angles, residual, singular, True, held, within


@kernel
def solve_arm(axes, lower, upper, firsts, sizes, links, kinds, targets, previous, world, tolerance):
    """Every group of an arm with joint axes (n, 3) and limits [lower, upper] (n,), in chain
    order: joint angles (M, N, n) [rad], residual and singular flags (G, M, N), singular counts
    (G,), the first group whose target is zero or not finite (-1: none; PREVIOUS_NOT_FINITE:
    `previous` is not) and whether every angle is within the limits.

    Group g has joints firsts[g] .. firsts[g] + sizes[g] - 1 and link direction links[g] (3,);
    kinds[g]: 0 (not given: its joints keep `previous`), ORIENTATION (targets[g] (M, N, 4)
    rotations) or DIRECTION (S2: [..., :3] directions). Targets are in the group's parent link
    frame, or with `world` in the world frame, turned into it here, in place (the parent link's
    orientation comes from the groups before, sample by sample: the source paper's local relative
    rotation q_parent⁻¹ q). M paths
    of N samples continue from previous (M, n); see `solve_group`.
    """
    groups, rows, samples, n = firsts.shape[0], targets.shape[1], targets.shape[2], axes.shape[0]
    angles = np.empty((rows, samples, n))
    residual, singular = np.zeros((groups, rows, samples)), np.zeros((groups, rows, samples), np.bool_)
    held, within = np.zeros(groups, np.int64), True
    for m in range(rows):
        if not finite(previous[m]):
            return angles, residual, singular, held, PREVIOUS_NOT_FINITE, False
        for s in range(samples):
            angles[m, s] = previous[m]
    for g in range(groups):
        if kinds[g] == 0:
            continue
        first, k, direction = firsts[g], sizes[g], kinds[g] == DIRECTION
        if world and first > 0:  # into the parent link's frame, in place
            for m in range(rows):
                for s in range(samples):
                    parent, target = conj(chain(axes, angles[m, s], 0, first)), targets[g, m, s]
                    if direction:
                        target[0], target[1], target[2] = rotate(parent, (target[0], target[1], target[2]))
                    else:
                        target[0], target[1], target[2], target[3] = qmul(
                            parent, (target[0], target[1], target[2], target[3]))
        solved, residual[g], singular[g], valid, held[g], inside = solve_group(
            axes[first:first + k], links[g], targets[g], previous, first, lower, upper, tolerance, direction)
        if not valid:
            return angles, residual, singular, held, g, False
        angles[:, :, first:first + k] = solved
        within = within and inside
    return angles, residual, singular, held, -1, within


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
