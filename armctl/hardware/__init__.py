"""Where joint angles go: real Dynamixel servos, a MuJoCo model or ideal servos, behind one contract.

Owns the `Backend` contract and its shared base (`backend`), `MujocoBackend` (`mujoco/`),
`DynamixelBackend` and its driver (`dynamixel/`) and `ProfileBackend` (`profile`, ideal
trapezoidal-profile servos). The backends are importable from here and each is loaded on
first use, so importing `armctl.hardware` pulls in neither MuJoCo nor dynamixel-sdk.
Imports `armctl.errors`, `armctl.config` (the arm), `armctl.dynamixel` (protocol facts) and
`armctl.scene` (the simulated model); backends know nothing of waypoints, plans or the loop.
"""

from importlib import import_module

from armctl.hardware.backend import Backend, JointState

_LAZY = {
    "MujocoBackend": "armctl.hardware.mujoco.backend",
    "DynamixelBackend": "armctl.hardware.dynamixel.backend",
    "ProfileBackend": "armctl.hardware.profile",
}

__all__ = ["Backend", "JointState", *_LAZY]


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
