"""The arm as a kinematic chain: forward kinematics, group orientation IK, tool-position IK.

Owns the `Arm` model built from an `ArmSpec` (`arm`), the compiled kernels that do the
numbers (`compiled`, `scalar_ops`, `chain`, `group_ik`, `branch_choice`) and the position IK
of the two layouts it solves (`position_ik`, `reach`, `spherical_ik`, `planar_ik`). Angles
[rad], lengths [m], quaternions (w, x, y, z); the base frame is the world frame.

Imports `armctl.errors`, `armctl.rotation` and `armctl.config`; never hardware, files on disk
or the planner.
"""

from armctl.kinematics.arm import GIMBAL_TOLERANCE, Arm, Group, IKSolution, Pose

__all__ = ["Arm", "Group", "Pose", "IKSolution", "GIMBAL_TOLERANCE"]
