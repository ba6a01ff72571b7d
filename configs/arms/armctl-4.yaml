# armctl-4: a 4-joint desk arm built from XM430-W350 servos (the project's reference arm).
# A 3-joint shoulder (yaw, pitch, roll) reaches every orientation of the upper arm; one
# elbow joint bends the forearm. At zero angle the upper arm points along +x.
# Link frames are not rotated: each joint's axis and origin are in its parent link's
# frame, which at zero angle is parallel to the world frame (x forward, z up).
# Gimbal lock of the shoulder: the yaw (z) and roll (x) axes line up when pitch = ±90°.
name: armctl-4
description: 4-DOF desk arm, 3-joint shoulder + 1-joint elbow, XM430-W350 servos
units: deg                          # angles below in degrees; lengths always metres
bus:
  protocol: 2.0                     # Dynamixel Protocol 2.0 (X-series)
  baudrate: 1000000                 # 1 Mbit/s: the X-series' usual arm setting
torque_off_on_exit: true            # servos go limp when armctl exits
joints:                             # chain order, base first
  - name: shoulder_yaw
    group: shoulder
    axis: [0, 0, 1]                 # turns about the vertical
    origin: [0, 0, 0.08]            # 8 cm above the base plate (servo horn height)
    limits: [-150, 150]             # ±150°: keeps the base cable from winding up
    max_velocity: 180               # °/s; the XM430-W350 tops out at 276°/s (46 rpm, 12 V)
    max_acceleration: 720           # °/s²: full speed in 0.25 s
    servo: {id: 1, model: XM430-W350, offset: 0, direction: 1}
  - name: shoulder_pitch
    group: shoulder
    axis: [0, 1, 0]                 # tilts the arm up and down (positive: +x towards -z)
    origin: [0, 0, 0.04]            # 4 cm above the yaw axis' horn
    limits: [-110, 110]             # ±110°: the bracket hits the yaw servo beyond this
    max_velocity: 180               # °/s
    max_acceleration: 720           # °/s²
    servo: {id: 2, model: XM430-W350, offset: 0, direction: 1}
  - name: shoulder_roll
    group: shoulder
    axis: [1, 0, 0]                 # along the upper arm: twists it
    origin: [0.03, 0, 0]            # 3 cm out along the upper arm
    limits: [-150, 150]             # ±150°: cable slack through the roll servo
    max_velocity: 180               # °/s
    max_acceleration: 720           # °/s²
    servo: {id: 3, model: XM430-W350, offset: 0, direction: 1}
  - name: elbow_pitch
    group: elbow
    axis: [0, 1, 0]                 # bends the forearm in the arm's plane
    origin: [0.15, 0, 0]            # 15 cm from the roll joint: the upper arm
    limits: [-145, 145]             # ±145°: the forearm folds back onto the upper arm
    max_velocity: 180               # °/s
    max_acceleration: 720           # °/s²
    servo: {id: 4, model: XM430-W350, offset: 0, direction: 1}
tool: [0.16, 0, 0]                  # tool point 16 cm out along the forearm [m]
poses:                              # named poses (`armctl move --pose NAME`, `run --end-pose NAME`)
  home: {shoulder_yaw: 0, shoulder_pitch: 0, shoulder_roll: 0, elbow_pitch: 0}   # the arm straight out
  # upper arm 5° short of upright, forearm folded back down along it: balanced, let go it stays
  rest: {shoulder_yaw: 0, shoulder_pitch: -85, shoulder_roll: 0, elbow_pitch: 140}
