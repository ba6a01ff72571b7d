"""Waypoints + arm -> a checked, timed plan: the last word before anything moves.

Owns `plan` (IK of every waypoint, timing from the limits, the dense check of limits,
joint speeds and collisions) and its result `Plan`. Imports `armctl.errors`, `armctl.rotation`,
`armctl.trajectory`, `armctl.config`, `armctl.kinematics` and `armctl.scene` (the collision
check, loaded with MuJoCo when a plan is made); never hardware or the control loop.
"""

from armctl.planning.planner import Keyframe, Plan, PlanOptions, plan

__all__ = ["plan", "Plan", "PlanOptions", "Keyframe"]
