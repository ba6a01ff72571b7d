"""armctl: drive Dynamixel robot arms through orientation waypoints.

The public API, in the order of the data flow::

    import armctl

    spec = armctl.load_arm("armctl-4")                       # an arm file or a preset name
    arm = armctl.Arm(spec)
    motion = armctl.plan(armctl.load_waypoints("configs/waypoints/wave.yaml"), arm)
    summary = armctl.run(motion, arm, armctl.MujocoBackend(spec))

Quaternions are numpy arrays of shape (..., 4) in (w, x, y, z) order; angles are radians,
lengths metres, times seconds. Every name below is loaded on first use, so `import armctl`
pulls in neither MuJoCo nor dynamixel-sdk (nor the compiled kinematics) until a program
touches the part that needs them. docs/architecture.md has the map of the packages.
"""

from importlib import import_module
from importlib.metadata import PackageNotFoundError, version

from armctl.errors import (ArmctlError, ConfigError, GimbalLockWarning, HardwareError, InputError, JointLimitError,
                           PlanningError, QuaternionError, ServoError, ShapeError, UnreachableError)

try:
    __version__ = version("armctl")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0.0.0+unknown"

_LAZY = {  # public name -> the module that defines it
    "load_arm": "armctl.config", "find_arm": "armctl.config", "load_waypoints": "armctl.config",
    "ArmSpec": "armctl.config",
    "Arm": "armctl.kinematics",
    "plan": "armctl.planning", "Plan": "armctl.planning",
    "run": "armctl.control", "SafetyLimits": "armctl.control", "RunSummary": "armctl.control",
    "Backend": "armctl.hardware", "JointState": "armctl.hardware",
    "MujocoBackend": "armctl.hardware", "DynamixelBackend": "armctl.hardware", "ProfileBackend": "armctl.hardware",
    "VirtualBus": "armctl.emulator",
}
_SUBPACKAGES = ("rotation", "trajectory", "config", "kinematics", "scene", "planning", "control", "dynamixel",
                "hardware", "emulator", "remote")

__all__ = ["__version__", "ArmctlError", "InputError", "QuaternionError", "ShapeError", "ConfigError", "PlanningError",
           "UnreachableError", "JointLimitError", "HardwareError", "ServoError", "GimbalLockWarning", *_LAZY,
           *_SUBPACKAGES]


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(import_module(_LAZY[name]), name)
    elif name in _SUBPACKAGES:
        value = import_module(f"armctl.{name}")
    else:
        raise AttributeError(f"module 'armctl' has no attribute {name!r}")
    globals()[name] = value  # looked up once
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
