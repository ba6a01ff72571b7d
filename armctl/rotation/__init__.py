"""Quaternions for rotations, knowing no arm: algebra, conversions, Euler angles, slerp.

Quaternions are arrays of shape (..., 4) in (w, x, y, z) order, Q = w + ix + jy + kz.
Every function broadcasts over leading axes. Angles are radians. Rotation of a vector
v by a unit quaternion q is q v q*; ``qmul(a, b)`` is the Hamilton product a·b, so b
is applied first. q and -q are the same rotation.

Owns the algebra (`algebra`), conversions to axis-angle, rotation vectors, two-vector
rotations and matrices (`conversions`), Euler angles (`euler`), the angle between and
slerp of rotations (`geodesic`), great arcs in any dimension and the blocked geometric
slerp (`sphere`, also `armctl.trajectory`'s), the formulas the kernels share (`formulas`)
and input checking (`checks`). Imports only `armctl.errors` (and numpy).
"""

from armctl.rotation.algebra import (IDENTITY, canonicalize, conj, inv, norm, normalize, qexp, qlog, qmul, qpow,
                                     relative, rotate)
from armctl.rotation.conversions import (from_axis_angle, from_matrix, from_rotvec, from_two_vectors, to_axis_angle,
                                         to_matrix, to_rotvec)
from armctl.rotation.euler import EULER_SEQUENCES, from_euler, to_euler
from armctl.rotation.geodesic import SLERP_FORMS, angle_between, slerp

__all__ = [
    "qmul", "conj", "inv", "norm", "normalize", "rotate", "qexp", "qlog", "qpow",
    "relative", "canonicalize", "from_axis_angle", "to_axis_angle", "from_rotvec",
    "to_rotvec", "from_two_vectors", "from_euler", "to_euler", "from_matrix", "to_matrix", "angle_between",
    "slerp", "SLERP_FORMS", "EULER_SEQUENCES", "IDENTITY",
]
