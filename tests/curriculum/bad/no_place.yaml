# validate runs the env's own samplers: these regions pass the resting-height grid check, yet no
# cube (a shelf 0.5 mm above it, inside the 1 mm contact margin) and no goal (a block 1 cm above the
# resting height, over the whole goal region: goals of z_m reach into it) can be placed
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
      - {name: block, size_m: [0.5, 0.2, 0.2], pos_m: [0.0, -0.225, 0.16]}
