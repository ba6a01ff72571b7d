"""The MuJoCo model generated from an arm file, so that every user of MuJoCo sees one geometry.

Owns the model builder (`model`: links, servo cases, joints, actuators, the scene of sim/),
the actuator parameters derived from each servo model's ratings (`actuators`), the collision
check on a copy of the model (`collisions`) and offscreen pictures of it with the camera that
frames the arm (`rendering`). Used by the MuJoCo backend, the planner and the views. Imports
`armctl.errors`, `armctl.resources`, `armctl.config` and `armctl.dynamixel` (servo data);
never a backend, the planner or the control loop.
"""
