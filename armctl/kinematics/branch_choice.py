"""Choosing one IK branch along a path of samples, and unwrapping it so joints never jump by 2π.

The group solvers (`armctl.kinematics.group_ik`) give, per sample, B candidate angle tuples wrapped to
(-π, π]. Along a path the raw candidate labels swap where the branches meet (at gimbal lock);
`relabel` makes each label continuous, `hold_first` holds the first angle where the group is
singular, `unwrap` unwraps each label from the previous configuration, and `choose` takes
the label whose path starts nearest the previous configuration and stays within the limits.
All are compiled kernels on one path (candidates (N, B, k), N samples, k joints) [rad];
`candidate_cost` ranks one sample's candidates (an array or a tuple) for the position IK.

The costs are a squared distance [rad²] from `previous` plus penalties large enough that they
decide before the distance does: reached before unreached, within the limits before past them,
less past before more past. They rely on the distance staying below PAST_LIMIT_COST: up to six
joints, each less than 400 rad from `previous` (an arm's limits lie within a servo turn, and
`previous` is a configuration it held or one near it).
"""

from __future__ import annotations

import math

import numpy as np

from armctl.kinematics.compiled import kernel
from armctl.kinematics.scalar_ops import wrap
from armctl.rotation.formulas import TWO_PI

# Any candidate within the limits must beat any outside: a squared distance [rad²] never reaches
# this (six joints 400 rad away would: 6 · 400² ≈ 1e6), so a cost below it also means "valid".
PAST_LIMIT_COST = 1e6
# Of candidates that all pass a limit, the one passing least must win (the search homes in on the
# limits; the error names the least bad angle): per radian past, so 0.1 rad less outweighs the
# distance between any two configurations of an arm's joint range (< 6 · (2π)² ≈ 240 rad²).
LIMIT_EXCESS_COST = 1e4
# An unreached candidate must lose to any reached one: more than the cost of a reached candidate
# that passes the limits as far as any can (`into_limits` leaves each joint less than π past:
# 1e6 + 1e4 · 6π + 240 < 1.2e6).
UNREACHED_COST = 1e7
# [rad²] labels whose first samples are this close to equally near `previous` start from the same
# place (they meet at a singularity): only there do the limits choose between them.
EQUALLY_NEAR = 1e-9


@kernel
def _gap(a, b):
    """Σ (1 - cos(a - b)) over joints, angles (k,): 0 when equal, half the squared gap when close."""
    total = 0.0
    for j in range(a.shape[0]):
        total += 1.0 - math.cos(a[j] - b[j])
    return total


@kernel
def relabel(candidates, singular):
    """Candidates (N, 2, k) relabelled in place so each label changes least from sample to
    sample; the singular (N,) samples keep theirs (both labels agree there) and are skipped."""
    k = candidates.shape[2]
    raw = np.empty((2, k))  # the last regular sample before relabelling
    flip, seen = False, False
    for n in range(candidates.shape[0]):
        if singular[n]:
            continue
        now = candidates[n]
        if seen and _gap(now[0], raw[1]) < _gap(now[0], raw[0]):
            flip = not flip
        raw[:] = now
        seen = True
        if flip:
            for j in range(k):
                now[0, j], now[1, j] = now[1, j], now[0, j]


@kernel
def hold_first(candidates, singular, start):
    """Candidates (N, B, k) with the first angle of the singular (N,) samples set, in place, to
    the last regular sample's (wrapped), or `start` [rad] before any."""
    for b in range(candidates.shape[1]):
        last = start
        for n in range(candidates.shape[0]):
            if singular[n]:
                candidates[n, b, 0] = last
            else:
                last = wrap(candidates[n, b, 0])


@kernel
def into_limits(angle, lower, upper):
    """The angle moved by a multiple of 2π into [lower, upper] if outside, or where no copy fits,
    to the copy that passes them least (limits less than 2π apart)."""
    if lower <= angle <= upper:
        return angle
    above = angle + TWO_PI * math.ceil((lower - angle) / TWO_PI)  # the smallest copy >= lower
    below = above - TWO_PI
    return above if above - upper <= lower - below else below


@kernel
def unwrap(candidates, previous, lower, upper):
    """Candidates (N, B, k) made paths, in place: each label's angles unwrapped along the samples
    from `previous` (k,), then shifted by a multiple of 2π per joint where that brings the first
    sample within [lower, upper] (k,) and the nearest copy is not."""
    for b in range(candidates.shape[1]):
        for j in range(candidates.shape[2]):
            last = previous[j]
            for n in range(candidates.shape[0]):
                raw = candidates[n, b, j]
                last = raw + TWO_PI * round((last - raw) / TWO_PI)
                candidates[n, b, j] = last
            shift = into_limits(candidates[0, b, j], lower[j], upper[j]) - candidates[0, b, j]
            if shift != 0.0:
                for n in range(candidates.shape[0]):
                    candidates[n, b, j] += shift


@kernel
def limit_excess(angles, lower, upper):
    """How far [rad] angles (k,) (an array or a tuple) lie past [lower, upper] (k,), summed over
    joints (0 within)."""
    excess = 0.0
    for j in range(len(angles)):
        excess += max(lower[j] - angles[j], 0.0) + max(angles[j] - upper[j], 0.0)
    return excess


@kernel
def limit_cost(angles, lower, upper):
    """0 for angles (k,) within the limits, else PAST_LIMIT_COST plus LIMIT_EXCESS_COST per radian
    past them."""
    excess = limit_excess(angles, lower, upper)
    return PAST_LIMIT_COST + LIMIT_EXCESS_COST * excess if excess > 0.0 else 0.0


@kernel
def outside_limits(angles, lower, upper):
    """True where any joint angle (k,) lies outside [lower, upper] (k,)."""
    for j in range(angles.shape[0]):
        if angles[j] < lower[j] or angles[j] > upper[j]:
            return True
    return False


@kernel
def _squared_distance(a, b):
    total = 0.0
    for j in range(len(a)):
        total += (a[j] - b[j]) ** 2
    return total


@kernel
def choose(paths, previous, lower, upper):
    """The label of paths (N, B, k) to take: one sample (N = 1): the one within [lower, upper]
    nearest `previous` (else the one passing the limits least; the caller's limit check reports
    it). A path (N > 1): the label nearest `previous` at sample 0, whatever its limits (the other
    would start with a jump away from where the arm is); only among labels starting equally near
    (at a singularity) does the path within the limits win."""
    labels = paths.shape[1]
    if labels == 1:
        return 0
    nearest_jump = np.inf
    for b in range(labels):
        nearest_jump = min(nearest_jump, _squared_distance(paths[0, b], previous))
    best, best_cost = 0, np.inf
    for b in range(labels):
        jump = _squared_distance(paths[0, b], previous)
        if paths.shape[0] > 1 and jump > nearest_jump + EQUALLY_NEAR:
            continue
        worst = 0.0
        for n in range(paths.shape[0]):
            worst = max(worst, limit_cost(paths[n, b], lower, upper))
        if worst + jump < best_cost:
            best, best_cost = b, worst + jump
    return best


@kernel
def candidate_cost(angles, previous, lower, upper):
    """How far candidate angles (k,) that reach the target are from `previous` (k,): the squared
    distance [rad²], plus `limit_cost` past [lower, upper]."""
    return limit_cost(angles, lower, upper) + _squared_distance(angles, previous)


@kernel
def trial_cost(angles, previous, lower, upper, reached):
    """`candidate_cost`, plus UNREACHED_COST where the angles do not reach the target."""
    cost = candidate_cost(angles, previous, lower, upper)
    return cost if reached else cost + UNREACHED_COST


@kernel
def is_valid(cost):
    """True where a `candidate_cost` or `trial_cost` is that of a candidate reached within the limits."""
    return cost < PAST_LIMIT_COST
