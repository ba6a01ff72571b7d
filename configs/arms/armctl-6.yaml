# armctl-6: armctl-4 plus a 2-joint wrist (pitch, roll) on lighter, faster XM430-W210s.
# Same frames as armctl-4: link frames are not rotated; each joint's axis and origin are
# in its parent link's frame, parallel to the world frame (x forward, z up) at zero angle.
# The 2-joint wrist points the tool (pitch) and turns it about its own axis (roll).
name: armctl-6
description: 6-DOF desk arm, 3-joint shoulder + elbow + 2-joint wrist
units: deg                          # angles below in degrees; lengths always metres
bus:
  protocol: 2.0                     # Dynamixel Protocol 2.0 (X-series)
  baudrate: 1000000                 # 1 Mbit/s
torque_off_on_exit: true            # servos go limp when armctl exits
joints:                             # chain order, base first
  - name: shoulder_yaw
    group: shoulder
    axis: [0, 0, 1]                 # turns about the vertical
    origin: [0, 0, 0.08]            # 8 cm above the base plate
    limits: [-150, 150]             # ±150°: base cable wind-up
    max_velocity: 180               # °/s; XM430-W350 no-load speed 276°/s at 12 V
    max_acceleration: 720           # °/s²: full speed in 0.25 s
    servo: {id: 1, model: XM430-W350, offset: 0, direction: 1}
  - name: shoulder_pitch
    group: shoulder
    axis: [0, 1, 0]                 # tilts the arm up and down
    origin: [0, 0, 0.04]            # 4 cm above the yaw horn
    limits: [-110, 110]             # ±110°: bracket against the yaw servo
    max_velocity: 180               # °/s
    max_acceleration: 720           # °/s²
    servo: {id: 2, model: XM430-W350, offset: 0, direction: 1}
  - name: shoulder_roll
    group: shoulder
    axis: [1, 0, 0]                 # along the upper arm
    origin: [0.03, 0, 0]            # 3 cm out along the upper arm
    limits: [-150, 150]             # ±150°: cable slack
    max_velocity: 180               # °/s
    max_acceleration: 720           # °/s²
    servo: {id: 3, model: XM430-W350, offset: 0, direction: 1}
  - name: elbow_pitch
    group: elbow
    axis: [0, 1, 0]                 # bends the forearm
    origin: [0.15, 0, 0]            # 15 cm upper arm
    limits: [-145, 145]             # ±145°: forearm folds onto the upper arm
    max_velocity: 180               # °/s
    max_acceleration: 720           # °/s²
    servo: {id: 4, model: XM430-W350, offset: 0, direction: 1}
  - name: wrist_pitch
    group: wrist
    axis: [0, 1, 0]                 # tips the hand up and down
    origin: [0.12, 0, 0]            # 12 cm forearm
    limits: [-110, 110]             # ±110°: the hand bracket hits the forearm beyond this
    max_velocity: 240               # °/s; XM430-W210 no-load speed 462°/s (77 rpm, 12 V)
    max_acceleration: 960           # °/s²: full speed in 0.25 s
    servo: {id: 5, model: XM430-W210, offset: 0, direction: 1}
  - name: wrist_roll
    group: wrist
    axis: [1, 0, 0]                 # along the hand: twists the tool
    origin: [0.03, 0, 0]            # 3 cm past the wrist pitch axis
    limits: [-170, 170]             # ±170°: inside the servo's one-turn position range
    max_velocity: 240               # °/s
    max_acceleration: 960           # °/s²
    servo: {id: 6, model: XM430-W210, offset: 0, direction: 1}
tool: [0.08, 0, 0]                  # tool point 8 cm past the roll joint [m]
poses:                              # named poses (`armctl move --pose NAME`, `run --end-pose NAME`)
  # upper arm leaning 15° back past upright, forearm folded onto it at its stop: let go it stays
  rest: {shoulder_yaw: 0, shoulder_pitch: -105, shoulder_roll: 0, elbow_pitch: 145, wrist_pitch: 0, wrist_roll: 0}
