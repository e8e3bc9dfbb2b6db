name: t
task: pushing
episode_steps: lots
object:
  region: {x_m: [-0.15, 0.15], y_m: [0.15, 0.30]}
goal:
  region: {x_m: [-0.20, 0.20], y_m: [-0.30, -0.15]}
gripper:
  start_m: [0.0419, -0.0009]
stages:
  - name: one
    delta: "0.9"
    obstacles: {name: box}
