name: t
task: reach
episode_steps: 50
goal:
  region: {x_m: [-0.20, 0.20], y_m: [-0.30, -0.15], z_m: [0.1, 0.2]}
gripper:
  start_m: [0.0419, -0.0009, 0.2]
stages:
  - name: one
    delta: 0.9
    obstacles: []
  - name: two
    delta: 0.9
    object: {condim: 6}
