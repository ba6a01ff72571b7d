"""How far a shoulder–elbow chain reaches, and the search over an IK's redundant parameters.

Used by `armctl.kinematics.spherical_ik` and `armctl.kinematics.planar_ik`: the elbow angles that set a distance,
the UnreachableError with the distance by which a point is out of reach, the codes of the
elbow side, and the search that retries a sample a default choice failed with other values
of a free parameter (swivel, tool pitch, wrist). Lengths [m], angles [rad]. `elbow_angles`,
`within`, `miss` and the searches are compiled kernels on one sample.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from armctl.kinematics.branch_choice import into_limits, is_valid, limit_excess, outside_limits, trial_cost
from armctl.kinematics.compiled import kernel
from armctl.errors import UnreachableError
from armctl.kinematics.scalar_ops import cross, dot, scale, sub, wrap

if TYPE_CHECKING:
    from armctl.kinematics.arm import Arm

GEOMETRY_TOLERANCE = 1e-9  # [m] or |sin|: axes meeting, parallel, in one plane; points on the shell
FREE, UP_ONLY, DOWN_ONLY = 0, 1, 2  # the elbow side in the kernels: searched, "up", "down"


class PositionRequest(NamedTuple):
    """What a position IK kernel (`spherical_ik.solve_points`, `planar_ik.solve_points`) is asked:
    S points, each solved from its own start."""

    points: np.ndarray  # (S, 3) [m] world: the tool's (or the wrist centre's) targets
    previous: np.ndarray  # (S, n) [rad] each sample's start
    from_previous: bool  # `previous` was given (else the rest pose: defaults do not follow it)
    parameter_given: bool  # the free parameter (spherical: the swivel, planar: the tool pitch) is given
    parameter: np.ndarray  # (S,) or (1,) for every sample [rad]: its value, where given
    elbow: int  # FREE, UP_ONLY or DOWN_ONLY
    wrist: bool  # the points are the wrist centre's (else the tool's)


class PositionSolution(NamedTuple):
    """What a position IK kernel gives for S samples; only `angles` when `valid`, else also what
    words the error (samples not finite are not solved)."""

    angles: np.ndarray  # (S, n) [rad]
    reached: np.ndarray  # (S,) bool: the point is within reach
    distance: np.ndarray  # (S,) [m] from the shoulder centre (planar: the pitch joint) to report
    reach: np.ndarray  # (S, 2) [m] the (nearest, farthest) distance the arm reaches there
    valid: bool  # every sample reached within the limits
    points_finite: bool  # every point is finite
    previous_finite: bool  # every start is finite


@kernel
def elbow_shape(upper, forearm, axis):
    """What sets the elbow angle θ for a distance, |upper + R(axis, θ) forearm|² = fixed + 2 rho
    cos(θ - phi): (phi [rad], rho, fixed [m²]); upper = shoulder centre -> elbow joint, forearm =
    elbow joint -> point in the elbow link frame [m]."""
    along = scale(dot(forearm, axis), axis)
    a, b = dot(upper, sub(forearm, along)), dot(upper, cross(axis, forearm))
    return math.atan2(b, a), math.hypot(a, b), dot(upper, upper) + dot(forearm, forearm) + 2.0 * dot(upper, along)


@kernel
def elbow_reach(shape):
    """The (nearest, farthest) distance [m] an elbow of `elbow_shape` reaches."""
    phi, rho, fixed = shape
    return math.sqrt(max(fixed - 2.0 * rho, 0.0)), math.sqrt(max(fixed + 2.0 * rho, 0.0))


@kernel
def elbow_opening(shape, distance):
    """cos and sin (>= 0) of the opening o with the elbow angles θ = phi ± o at the distance [m]
    (clipped to the nearest bound out of reach)."""
    phi, rho, fixed = shape
    cosine = min(max(0.5 * (distance * distance - fixed) / rho, -1.0), 1.0)
    return cosine, math.sqrt(1.0 - cosine * cosine)


@kernel
def elbow_angles(upper, forearm, axis, distance):
    """The two θ with |upper + R(axis, θ) forearm| = distance [m], and the (nearest, farthest)
    distance the elbow reaches (see `elbow_shape`). Out of reach the nearest bound's angle is
    given (the caller raises)."""
    shape = elbow_shape(upper, forearm, axis)
    cosine, sine = elbow_opening(shape, distance)
    opening = math.atan2(sine, cosine)
    return (wrap(shape[0] + opening), wrap(shape[0] - opening)), elbow_reach(shape)


@kernel
def within(bounds, distance):
    """True where the distance [m] lies in [nearest, farthest] (with a relative slack)."""
    slack = GEOMETRY_TOLERANCE * (1.0 + bounds[1])
    return bounds[0] - slack <= distance <= bounds[1] + slack


@kernel
def miss(bounds, distance):
    """By how much [m] the distance lies outside [nearest, farthest] (0 inside)."""
    return max(bounds[0] - distance, distance - bounds[1], 0.0)


def raise_unreachable(arm: Arm, points: np.ndarray, distance: np.ndarray, reach: np.ndarray) -> None:
    """UnreachableError for the sample farthest outside [reach[..., 0], reach[..., 1]] (if any)."""
    short = reach[..., 0] - distance
    far = distance - reach[..., 1]
    out = np.maximum(short, far)
    if not np.any(out > GEOMETRY_TOLERANCE * (1.0 + reach[..., 1])):
        return
    where = np.unravel_index(np.argmax(out), out.shape) if out.ndim else ()
    side = "closer than the arm can fold" if short[where] > far[where] else "farther than the arm reaches"
    at = f" (sample {where[0] if len(where) == 1 else where})" if where else ""
    raise UnreachableError(
        f"arm {arm.name}: point {np.round(points[where], 6).tolist()} is {out[where] * 1000:.3f} mm "
        f"{side}{at}: its distance from the shoulder is {distance[where]:.6f} m, reachable "
        f"{reach[where][0]:.6f} .. {reach[where][1]:.6f} m", distance=float(out[where]))


@kernel
def evenly_spaced(first, span, count):
    """(count,) values first + span·i/count, i = 0 .. count - 1 (a full turn when span = 2π)."""
    values = np.empty(count)
    for i in range(count):
        values[i] = first + span * i / count
    return values


class SearchRounds(NamedTuple):
    """How far a `search` goes past its first grid of values."""

    zoom: int  # rounds zooming in around the values nearest to valid, while none is valid
    refine: int  # rounds halving the spacing around the best valid value


ZOOM_ROUNDS = 2  # searches zoom in twice around the values that came closest to the limits
ZOOM_CENTRES = 4  # how many of those values
ZOOM_POINTS = 9  # values tried across ± one spacing around each
REFINE_ROUNDS = 4  # then the best value is refined by ± spacing/2, /4, /8, /16
# Which tries came closest, while no value is valid: how far each is from working, the radians its
# angles pass the limits by, plus for a try that does not reach the point
MISS_PENALTY = 10.0  # [rad]: it ranks behind every try that reaches past the limits by less in all
#                      (each joint ends less than π past them: only three or more far past lose)
REACH_WEIGHT = 100.0  # [rad/m] × its miss: of the tries that miss, the nearer ranks first; out of
#                       reach weighs more than past a limit (1 cm as 1 rad, which turns a 0.3 m
#                       arm's tool by 30 cm)


class Trial(NamedTuple):
    """What one value of a free parameter gives (a `search`'s solve, and the search itself)."""

    angles: np.ndarray  # (n,) [rad] the candidate nearest `previous`
    reached: bool  # the point is within reach (the search: for some value tried)
    miss: float  # [m] how far the point lies out of reach (0 within)


@kernel
def _no_bound(context, value):
    return 0.0


def searcher(solve, bound=_no_bound):
    """A compiled `search` for the free parameter that the kernel solve(context, value) solves with:
    it gives the `Trial` of one value [rad]. bound(context, value), if given, is a lower bound of
    the squared distance from `previous` of any valid candidate that value gives: values are
    tried in increasing bound, and once one is valid, those whose bound exceeds the best so far
    are skipped (the result is the same). (A kernel taking `solve` as an argument could not be
    cached on disk; one made per `solve` can.)"""

    @kernel
    def search(context, start, previous, lower, upper, values, rounds):
        """Retry a sample whose `start` trial failed (not reached, or past a limit) with other
        values of the free parameter; gives the best `Trial` (reached: by any value tried).

        values: (G,) evenly spaced first tries. If they all fail, values spanning ± one spacing
        around the ZOOM_CENTRES values nearest to working are tried, `rounds.zoom` times, so a
        narrow window of good values is not missed. Once one is valid, the best is refined
        `rounds.refine` times: the values half as far on either side of it (halving each
        round) replace it where nearer. The candidate reached and within the limits [lower,
        upper] (n,) nearest `previous` (n,) wins.
        """
        if start.reached and not outside_limits(start.angles, lower, upper):
            return start
        n = start.angles.shape[0]
        best, hit_any, best_miss = start.angles.copy(), start.reached, start.miss
        for j in range(n):
            best[j] = into_limits(best[j], lower[j], upper[j])
        best_cost = trial_cost(best, previous, lower, upper, start.reached)
        best_value = np.nan
        trial = values
        spacing = abs(values[1] - values[0]) if len(values) > 1 else -1.0
        window = np.linspace(-1.0, 1.0, ZOOM_POINTS)
        tried = np.empty(n)
        refine_rounds = rounds.refine
        for zoom in range(rounds.zoom + 1 + rounds.refine):
            count = len(trial)
            excess, bounds = np.empty(count), np.empty(count)
            for g in range(count):
                bounds[g] = bound(context, trial[g])
            for g in np.argsort(bounds, kind="mergesort"):
                if is_valid(best_cost) and bounds[g] >= best_cost:  # a valid best no later value can beat
                    excess[g] = np.inf
                    continue
                solved = solve(context, trial[g])
                for j in range(n):
                    tried[j] = into_limits(solved.angles[j], lower[j], upper[j])
                excess[g] = limit_excess(tried, lower, upper) + (0.0 if solved.reached else MISS_PENALTY) \
                    + REACH_WEIGHT * solved.miss
                hit_any = hit_any or solved.reached
                cost = trial_cost(tried, previous, lower, upper, solved.reached)
                if cost < best_cost:
                    best[:], best_cost, best_value, best_miss = tried, cost, trial[g], solved.miss
            if spacing < 0.0:
                break
            if is_valid(best_cost):  # refine around the best
                if refine_rounds == 0:
                    break
                refine_rounds -= 1
                spacing *= 0.5
                trial = np.array([best_value - spacing, best_value + spacing])
                continue
            if zoom >= rounds.zoom:
                break
            centres = trial[np.argsort(excess, kind="mergesort")[:ZOOM_CENTRES]]
            trial = np.empty(ZOOM_POINTS * len(centres))
            for w in range(ZOOM_POINTS):
                for c in range(len(centres)):
                    trial[w * len(centres) + c] = centres[c] + window[w] * spacing
            spacing *= 2.0 / (ZOOM_POINTS - 1)
        return Trial(best, hit_any, best_miss)

    return search
