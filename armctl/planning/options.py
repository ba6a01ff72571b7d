"""The planner's tolerances and margins (`PlanOptions`)."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class PlanOptions:
    """Tolerances and margins of the planner."""

    residual_tolerance: float = math.radians(1.0)  # [rad] what an under-actuated group may miss
    speed_margin: float = 0.8  # auto timing uses this fraction of each joint's max_velocity
    min_segment: float = 0.25  # [s] shortest auto-timed segment
    check_rate: float = 200.0  # [Hz] density of the post-IK limit check
    stretch_rounds: int = 6  # how often an auto-timed segment may be stretched
