# PyYAML follows YAML 1.1: 5e-2 (no dot) and 0.9e0 (no exponent sign) are strings, not numbers
name: t
task: push
episode_steps: 50
distance_threshold_m: 5e-2
object:
  region: {x_m: [-0.15, 0.15], y_m: [0.15, 0.30]}
goal:
  region: {x_m: [-0.20, 0.20], y_m: [-0.30, -0.15]}
gripper:
  start_m: [0.0419, -0.0009, -0.045]
stages:
  - name: one
    delta: 0.9e0
    obstacles: []
