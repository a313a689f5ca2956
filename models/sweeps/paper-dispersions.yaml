# The paper mission (models/missions/paper-circle.yaml), 40 runs: every initial joint angle
# dispersed by up to ±2 deg and the target spacecraft's position by up to ±1 cm on each axis
# (uniform, added to the paper's values). `flyalong sweep models/sweeps/paper-dispersions.yaml`
# runs it on a local Ray instance (RAY_ADDRESS: on a cluster); docs/sweeps.md.
id: paper-dispersions
description: Paper mission, initial joints ±2 deg and target position ±1 cm
mission: ../missions/paper-circle.yaml
runs: 40
seed: 2026
retries: 1
timeout: 300      # s of wall time per attempt (a run takes a few seconds)
dispersions:
  - {path: "initial.joints_deg[0]", distribution: uniform, low: -2, high: 2}
  - {path: "initial.joints_deg[1]", distribution: uniform, low: -2, high: 2}
  - {path: "initial.joints_deg[2]", distribution: uniform, low: -2, high: 2}
  - {path: "initial.joints_deg[3]", distribution: uniform, low: -2, high: 2}
  - {path: "initial.joints_deg[4]", distribution: uniform, low: -2, high: 2}
  - {path: "initial.joints_deg[5]", distribution: uniform, low: -2, high: 2}
  - {path: "target.pose.position[0]", distribution: uniform, low: -0.01, high: 0.01}
  - {path: "target.pose.position[1]", distribution: uniform, low: -0.01, high: 0.01}
  - {path: "target.pose.position[2]", distribution: uniform, low: -0.01, high: 0.01}
