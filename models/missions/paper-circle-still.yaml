# The paper's mission with an approach that keeps the carrier still: the same start, circle and
# hold as paper-circle.yaml, but the approach is the joint path that turns the carrier least
# (minimise: base-rotation; docs/physics.md) instead of the probe's straight line, which turns
# it about 9.4 deg before the circle begins. The probe arrives at the circle's start with its
# starting orientation, as on the straight line. Centre frame T_c of eq. (13): origin
# (1.74, -0.135, -0.135) m, rotation [[1,0,0],[0,cos30,sin30],[0,-sin30,cos30]] = a roll of -30 deg.
id: paper-circle-still
description: Paper mission with a drift-minimising approach - the carrier barely turns before the circle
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
    minimise: base-rotation
  - type: circle
    frame:
      position: [1.74, -0.135, -0.135]
      rotation: [[1, 0, 0], [0, 0.8660254037844387, 0.5], [0, -0.5, 0.8660254037844387]]
    radius: 0.35
    duration: 60
    profile: trapezoid
    blend: 0.2
  - type: hold
    duration: 5
control:
  rate_hz: 1000
state_rate_hz: 100
