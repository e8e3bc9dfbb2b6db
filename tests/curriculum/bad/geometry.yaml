name: t
task: push
episode_steps: 50
object:
  region: {x_m: [-0.15, 0.15], y_m: [0.15, 0.30]}
goal:
  region: {x_m: [-0.20, 0.20], y_m: [-0.30, -0.15]}
gripper:
  start_m: [0.0419, -0.0009, -0.045]
stages:
  - name: one
    delta: 0.9
    add:
      - {name: lid, size_m: [0.5, 0.3, 0.1], pos_m: [0.0, 0.2]}
      - {name: partial, size_m: [0.2, 0.1, 0.1], pos_m: [0.0, -0.15]}
      - {name: at_gripper, size_m: [0.05, 0.05, 0.1], pos_m: [0.06, 0.0]}
      - {name: sunk, size_m: [0.02, 0.02, 0.1], pos_m: [-0.2, 0.0, 0.0]}
  - name: same
    delta: 0.9
    add: []
