"""The live 3D viewer (viser): the robot, the target, the plan, the drift, playback.

`model` (pure: what was received, what to draw), `history` (bounded thinning record),
`playback` (the play head), `robot_scene` (URDF → scene tree + forward kinematics),
`recording` (MCAP in), and the viser wiring: `scene`, `panel`, `app`; `service` puts it on
the bus, `cli` adds `flyalong view FILE`.
"""
