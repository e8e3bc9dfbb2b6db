name: 3t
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
      - {name: "box one", size_m: [0.2, 0.02, 0.1], pos_m: [0.0, 0.05]}
