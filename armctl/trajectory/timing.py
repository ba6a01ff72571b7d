"""Time scalings of one path segment: s(τ), s'(τ), s''(τ) for τ in [0, 1].

A segment of duration h maps time t to τ = (t - t0) / h and then to the path parameter
s(τ) in [0, 1] (s(0) = 0, s(1) = 1). The chain rule gives ds/dt = s'(τ) / h and
d²s/dt² = s''(τ) / h².

- "linear": s = τ, constant speed along the segment (Shoemake's slerp).
- "minimum-jerk": s = 10τ³ − 15τ⁴ + 6τ⁵, the quintic of Flash & Hogan (1985), "The
  coordination of arm movements", J. Neurosci. 5(7): the only quintic with zero velocity
  and acceleration at both ends, so a joint group comes to rest at every waypoint.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from armctl.errors import InputError

__all__ = ["EASINGS", "TimeScaling", "scale", "scale_segments", "eased_segments", "check_easing"]

EASINGS = ("linear", "minimum-jerk")


class TimeScaling(NamedTuple):
    """s(τ) and its first two derivatives with respect to τ, each shaped like τ."""

    s: np.ndarray
    ds: np.ndarray   # s'(τ)
    dds: np.ndarray  # s''(τ)


def check_easing(name: str) -> str:
    """`name` if it is one of EASINGS, else InputError listing the choices."""
    if name not in EASINGS:
        raise InputError(f"easing must be one of {', '.join(map(repr, EASINGS))}; got {name!r}")
    return name


def scale(name: str, tau) -> TimeScaling:
    """The time scaling `name` ("linear" | "minimum-jerk") at τ (any shape, in [0, 1])."""
    check_easing(name)
    tau = np.asarray(tau, dtype=float)
    if name == "linear":
        return TimeScaling(tau.copy(), np.ones_like(tau), np.zeros_like(tau))
    # minimum-jerk, in Horner form: s = τ³(10 − 15τ + 6τ²)
    tau2 = tau * tau
    return TimeScaling(
        tau2 * tau * (10.0 + tau * (-15.0 + 6.0 * tau)),
        30.0 * tau2 * (1.0 + tau * (-2.0 + tau)),   # 30τ²(1 − τ)²
        60.0 * tau * (1.0 + tau * (-3.0 + 2.0 * tau)),  # 60τ(1 − τ)(1 − 2τ)
    )


def eased_segments(easings) -> np.ndarray:
    """Per segment, whether its easing (names checked) is minimum-jerk: `scale_segments`' mask,
    worked out once per path so that sampling costs nothing per segment."""
    return np.array([check_easing(name) == "minimum-jerk" for name in easings], dtype=bool)


def scale_segments(easings, segment: np.ndarray, tau) -> TimeScaling:
    """Each τ scaled by the easing of its segment: easings[segment] (vectorized, no loop).

    easings: one name per segment, or their `eased_segments` mask; segment: int array shaped like τ.
    """
    eased = easings if isinstance(easings, np.ndarray) else eased_segments(easings)
    tau = np.asarray(tau, dtype=float)
    if not eased.any():
        return scale("linear", tau)
    smooth = scale("minimum-jerk", tau)
    if eased.all():
        return smooth
    mask = eased[segment]
    return TimeScaling(np.where(mask, smooth.s, tau), np.where(mask, smooth.ds, 1.0),
                       np.where(mask, smooth.dds, 0.0))
