# A wall covering the whole cube area: no place to put the cube.
name: blocked
task: push
episode_steps: 50
object:
  region: {x_m: [-0.05, 0.05], y_m: [0.15, 0.25]}
goal:
  region: {x_m: [-0.20, 0.20], y_m: [-0.35, -0.15]}
gripper:
  start_m: [0.0419, -0.0009, -0.045]
stages:
  - name: open
    delta: 0.9
    obstacles: []
  - name: blocked
    delta: 0.9
    obstacles:
      - {name: slab, size_m: [0.2, 0.2, 0.05], pos_m: [0.0, 0.2]}
