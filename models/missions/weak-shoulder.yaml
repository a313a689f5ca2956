# The paper's mission with a chaser too weak for it: models/chaser-weak is the chaser with the
# effort limit of joint2 (shoulder pitch) at 0.2 N m, below the 0.30 N m the paper mission needs
# of it (already in the approach). It fails `torque-limit` at the first state over the limit.
id: weak-shoulder
description: The paper mission flown by a chaser whose shoulder-pitch motor (joint2) gives only 0.2 N m
robot: chaser-weak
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
  - type: hold
    duration: 5
control:
  rate_hz: 1000
state_rate_hz: 100
