# The paper's mission with its phase 3 (section 1: 1) approach, 2) the measurement, 3) the arm
# parks, 4) the carrier is stabilised again): paper-circle.yaml's approach and closed circle of
# radius 0.35 m over the target's top face, then the arm stows. The stow is a joint-space path
# (quintic, at rest at both ends) from the joints the flight has when the circle ends to the
# chaser's SRDF group_state "stowed" (models/chaser/chaser.srdf): booms folded over the
# carrier's top face. Its longest move, joint 2's 173 deg, needs 16.2 s at the 0.35 rad/s rate
# limit; 20 s keeps it at 81 %. The carrier's attitude control is still off: the stow turns it
# (the summary's `stows`). The short hold after it shows the arm at rest at the stowed joints.
# Centre frame T_c of eq. (13): origin (1.74, -0.135, -0.135) m, a roll of -30 deg.
id: paper-stow
description: Paper mission with phase 3 - after the closed circle the arm stows
robot: chaser
initial:
  joints_deg: [175, -40, -120, 0, 240, 5]
target:
  model: target
  pose:
    position: [1.74, -0.485, -0.741]   # inspected face 0.10 m below the circle's plane
    rpy_deg: [-30, 0, 0]
trajectory:
  - type: approach
    duration: 20
  - type: circle
    frame:
      position: [1.74, -0.135, -0.135]
      rotation: [[1, 0, 0], [0, 0.8660254037844387, 0.5], [0, -0.5, 0.8660254037844387]]
    radius: 0.35
    duration: 60
    profile: trapezoid
    blend: 0.2
  - type: stow
    duration: 20
  - type: hold
    duration: 2
control:
  rate_hz: 1000
state_rate_hz: 100
