# The ROBOTIS OpenMANIPULATOR-X nods, turns and reaches. Its "shoulder" is waist yaw +
# shoulder pitch, two joints that can only point the upper arm: its orientation targets
# are projected onto what the joints reach (a target they miss by more than 1° is
# refused), and between waypoints the pointing direction is slerped on S² with the
# geometric formula. Elbow and wrist are 1-joint groups, given their angles.
arm: ../arms/openmanipulator-x.yaml
units: deg
waypoints:
  - name: home
    shoulder: {euler: [0, 0, 0], seq: ZYX}
    elbow: {angle: 0}
    wrist: {angle: 0}
  - name: ready
    duration: 1.5
    shoulder: {euler: [0, 20, 0], seq: ZYX}      # yaw 0, pitch 20: lean forward
    elbow: {angle: 30}
    wrist: {angle: -30}                          # the gripper 20° below level, 5 cm above the table
  - name: turn left
    shoulder: {euler: [60, 20, 0], seq: ZYX}     # yaw 60: turn the waist, lean forward
    elbow: {angle: 10}
    wrist: {angle: 20}                           # gripper 50° down, 3 cm above the table
  - name: face front
    shoulder: {euler: [0, 20, 0], seq: ZYX}
    elbow: {angle: 10}
    wrist: {angle: 20}
  - name: reach
    tool: {position: [0.26, 0.0, 0.06], tool_pitch: 50}   # in front, gripper pitched down 50°
    hold: 0.5
  - name: turn right
    shoulder: {euler: [-60, 0, 0], seq: ZYX}
    elbow: {angle: -20}
    wrist: {angle: 20}
  - name: home
    duration: 2.0
    shoulder: {quat: [1, 0, 0, 0]}
    elbow: {angle: 0}
    wrist: {angle: 0}
