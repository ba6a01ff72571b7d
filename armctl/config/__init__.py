"""Arm and waypoint files read into validated, typed objects; every error names file:line and field.

Owns the bounded YAML reader (`yaml_reader`), the YAML tree with lines (`yamltree`), the arm
description types and their rules (`arm`), the arm-file reader and the presets (`arm_file`)
and the waypoint-file reader (`waypoints`). Values are SI inside (radians, metres, seconds)
whatever `units` a file used. Imports `armctl.errors`, `armctl.resources`, `armctl.rotation`
(orientation forms), `armctl.trajectory` (the names of interpolations and easings) and `armctl.dynamixel` (servo
models, ticks, baud rates); never `armctl.hardware`, the kinematics or the planner.
"""

from armctl.config.arm import ArmSpec, BusSpec, JointSpec, ServoSpec
from armctl.config.arm_file import find_arm, load_arm, preset_names
from armctl.config.waypoints import GroupTarget, ToolTarget, Waypoint, WaypointFile, load_waypoints

__all__ = ["ArmSpec", "JointSpec", "ServoSpec", "BusSpec", "load_arm", "find_arm", "preset_names",
           "WaypointFile", "Waypoint", "GroupTarget", "ToolTarget", "load_waypoints"]
