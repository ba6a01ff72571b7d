"""Paths through time on S³, S² and S¹, knowing no arm: the planner's interpolation layer.

Owns the time scalings of a segment (`timing`), great arcs and the C1 cumulative Bézier on
the sphere (`curves`), the C2 rotation-vector spline (`spline`), a 1-joint group's angle path
(`angle_path`) and the keyframed paths and their bundle (`paths`). Quaternions (w, x, y, z),
times [s], angular rates [rad/s] in the keyframes' frame.

Imports only `armctl.errors` and `armctl.rotation`: nothing of arms, files or hardware.
"""

from armctl.trajectory.angle_path import AnglePath, AngleSample
from armctl.trajectory.curves import BOUNDARIES, sphere_slerp
from armctl.trajectory.paths import (INTERPOLATIONS, DirectionPath, DirectionSample, OrientationPath, PathSample,
                                     Trajectory)
from armctl.trajectory.timing import EASINGS, TimeScaling, scale, scale_segments

__all__ = ["INTERPOLATIONS", "BOUNDARIES", "EASINGS", "OrientationPath", "DirectionPath", "AnglePath", "Trajectory",
           "PathSample", "DirectionSample", "AngleSample", "TimeScaling", "scale", "scale_segments", "sphere_slerp"]
