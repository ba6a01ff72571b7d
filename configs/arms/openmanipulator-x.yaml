# ROBOTIS OpenMANIPULATOR-X (RM-X52-TNM): 4 joints on XM430-W350-T servos, gripper not modelled.
#
# Sources (every number below names one of them):
#   [S] ROBOTIS e-manual, "OpenMANIPULATOR-X > Specification":
#       https://emanual.robotis.com/docs/en/platform/openmanipulator_x/specification/
#       (actuator XM430-W350-T, 12 V, joint speed 46 rpm, reach 380 mm)
#   [U] ROBOTIS' URDF, github.com/ROBOTIS-GIT/open_manipulator,
#       open_manipulator_x_description/urdf/open_manipulator_x.urdf.xacro
#       (joint1..joint4 and end_effector_joint: <origin>, <axis>, <limit>); the e-manual's
#       "Understanding URDF" section quotes the same joint1.
# The URDF's joint origins carry rpy="0 0 0", so its link frames are not rotated, as armctl
# expects: each origin and axis below is in the parent link frame, parallel to the world.
# At zero angle the upper arm stands up (joint3 sits 0.128 m up, 0.024 m forward of joint2).
# Servo ids 11..14 are ROBOTIS' factory ids for this arm (the gripper is 15).
# offset 0, direction 1: ROBOTIS mounts each servo so that its centre tick (2048) is the URDF's
# 0 rad and the URDF's positive sense is the servo's; check it on your unit.
name: openmanipulator-x
description: ROBOTIS OpenMANIPULATOR-X, 4 DOF (gripper not modelled), XM430-W350-T servos
units: rad                          # angles below in radians, as the URDF gives them
bus:
  protocol: 2.0                     # Dynamixel Protocol 2.0
  baudrate: 1000000                 # 1 Mbit/s, ROBOTIS' setting for this arm
torque_off_on_exit: true            # servos go limp when armctl exits
joints:                             # chain order, base first
  - name: waist_yaw                 # [U] joint1
    group: shoulder                 # waist yaw + shoulder pitch: a 2-DOF "shoulder" that points the upper arm
    axis: [0, 0, 1]                 # [U] joint1 axis
    origin: [0.012, 0, 0.017]       # [U] joint1 origin, in the base (link1) frame [m]
    limits: [-3.14, 3.14]           # [U] ±pi; trimmed to 3.14 because +pi is tick 4096, one past
                                    #     the position-mode range 0..4095
    max_velocity: 4.8               # [U] velocity="4.8" rad/s; [S] 46 rpm = 4.82 rad/s
    # max_acceleration: not published by ROBOTIS; armctl's default, 20 rad/s², applies
    servo: {id: 11, model: XM430-W350, offset: 0, direction: 1}
  - name: shoulder_pitch            # [U] joint2
    group: shoulder
    axis: [0, 1, 0]                 # [U] joint2 axis
    origin: [0, 0, 0.0595]          # [U] joint2 origin [m]
    limits: [-1.5, 1.5]             # [U] joint2 lower/upper [rad]
    max_velocity: 4.8               # [U] [rad/s]
    servo: {id: 12, model: XM430-W350, offset: 0, direction: 1}
  - name: elbow_pitch               # [U] joint3
    group: elbow
    axis: [0, 1, 0]                 # [U] joint3 axis
    origin: [0.024, 0, 0.128]       # [U] joint3 origin [m]
    limits: [-1.5, 1.4]             # [U] joint3 lower/upper [rad]
    max_velocity: 4.8               # [U] [rad/s]
    servo: {id: 13, model: XM430-W350, offset: 0, direction: 1}
  - name: wrist_pitch               # [U] joint4
    group: wrist
    axis: [0, 1, 0]                 # [U] joint4 axis
    origin: [0.124, 0, 0]           # [U] joint4 origin [m]
    limits: [-1.7, 1.97]            # [U] joint4 lower/upper [rad]
    max_velocity: 4.8               # [U] [rad/s]
    servo: {id: 14, model: XM430-W350, offset: 0, direction: 1}
tool: [0.126, 0, 0]                 # [U] end_effector_joint origin in link5 (the wrist link) [m]
poses:                              # named poses (`armctl move --pose NAME`, `run --end-pose NAME`) [rad]
  # the upper arm tipped back and the forearm folded down onto it, near their stops: let go it stays
  rest: {waist_yaw: 0, shoulder_pitch: -1.45, elbow_pitch: 1.35, wrist_pitch: 0}
