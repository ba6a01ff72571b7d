# armctl-4 moves its tool from one side of a coffee mug to the other and goes over it. The
# mug is declared as an obstacle (a vertical cylinder, metres in the base frame); the planner
# keeps every part of the arm `clearance` away from it, from the table and from itself, at
# every check sample. Going straight from "right of the mug" to "left of the mug", the
# forearm would pass 8 mm from the mug, inside the clearance (delete "over the mug" and
# `armctl plan` names the segment, the time, "forearm and coffee_mug" and the distance).
arm: ../arms/armctl-4.yaml
units: deg
clearance: 0.01                       # [m] keep 1 cm from the mug, the table and itself
obstacles:
  - name: coffee_mug
    cylinder: {center: [0.24, 0.0, 0.035], radius: 0.04, height: 0.07}   # 7 cm tall, on the table
waypoints:
  - name: home
    shoulder: {quat: [1, 0, 0, 0]}
    elbow: {angle: 0}
  - name: right of the mug
    tool: [0.22, -0.13, 0.06]
  - name: over the mug
    tool: [0.22, 0.0, 0.19]
  - name: left of the mug
    tool: [0.22, 0.13, 0.06]
    hold: 0.3
  - name: home
    duration: 2.0
    shoulder: {quat: [1, 0, 0, 0]}
    elbow: {angle: 0}
