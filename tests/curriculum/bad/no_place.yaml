# validate runs the env's own samplers: these regions pass the grid checks, yet no cube (a shelf
# 0.5 mm above it, inside the 1 mm contact margin) and no goal (two blocks, each over half of the
# goal region at every goal height of z_m) can be placed
name: t
task: push
episode_steps: 50
object:
  region: {x_m: [-0.15, 0.15], y_m: [0.15, 0.30]}
goal:
  region: {x_m: [-0.20, 0.20], y_m: [-0.30, -0.15], z_m: [0.05, 0.15]}
gripper:
  start_m: [0.0419, -0.0009, -0.045]
stages:
  - name: one
    delta: 0.9
    add:
      - {name: shelf, size_m: [0.4, 0.2, 0.05], pos_m: [0.0, 0.225, 0.0755]}
      - {name: block, size_m: [0.25, 0.2, 0.2], pos_m: [-0.125, -0.225, 0.16]}
      - {name: block2, size_m: [0.25, 0.2, 0.2], pos_m: [0.125, -0.225, 0.16]}
