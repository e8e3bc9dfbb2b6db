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
    obstacles: []
  - name: two
    delta: 0.9
    object: {condim: 5, friction: [0.0, 0.005, 0.0001]}
  - name: three
    delta: 0.9
    object: {mass_kg: 1.0}
