"""The MuJoCo model generated from an arm file, so that every user of MuJoCo sees one geometry.

Owns the model builder (`model`: links, servo cases, joints, actuators, the scene of sim/) and
the actuator parameters derived from each servo model's ratings (`actuators`). Used by the
MuJoCo backend (and later the planner's collision check and the views). Imports
`armctl.errors`, `armctl.resources`, `armctl.config` and `armctl.dynamixel` (servo data);
never a backend, the planner or the control loop.
"""
