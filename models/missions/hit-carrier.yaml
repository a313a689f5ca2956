# What it shows: a joint-space path that drives the arm into its own carrier. From the paper's
# initial joints, joint 2 swings boom 1 forward and joint 3 opens the elbow: a stow manoeuvre
# planned on stick-figure links, ignoring the links' thickness, that folds the detector down
# onto the carrier's bus. Verdict `collision`, first pair end_detector / carrier/bus at
# t ≈ 8.40 s. The kinematics flies it regardless (it knows nothing of shapes): the collision
# service is what says the mission must not be flown.
id: hit-carrier
description: Joint path that folds the detector into the carrier's bus
robot: chaser
initial:
  joints_deg: [175, -40, -120, 0, 240, 5]
target:
  model: target
  pose:
    position: [1.74, -0.485, -0.741]
    rpy_deg: [-30, 0, 0]
trajectory:
  - type: joints
    unit: deg
    waypoints:
      - [175, 10, -30, 0, 240, 5]
    duration: 12
  - type: hold
    duration: 2
control:
  rate_hz: 1000
state_rate_hz: 100
