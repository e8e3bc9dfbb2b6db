# yaml-language-server: $schema=../../schemas/curriculum.schema.json
# The final environment of the paper's FetchPush curriculum (curricula/push.yaml, its last stage
# 'middle_block') as a one-stage file: the input of `coher-kit curriculum generate`
# (docs/curriculum-generation.md) and of `coher-kit train --difficulty auto`.
name: push_final
description: COHER FetchPush, the final stage only (paper Fig. 2, stage 4)
task: push
robot: fetch
episode_steps: 100
distance_threshold_m: 0.05
table:
  size_m: [0.5, 0.7, 0.4]
object:
  half_size_m: 0.025
  mass_kg: 2.0
  condim: 3
  region: {x_m: [-0.15, 0.15], y_m: [0.15, 0.35]}
goal:
  region: {x_m: [-0.20, 0.20], y_m: [-0.35, -0.15]}
  air_probability: 0.0
gripper:
  start_m: [0.0419, -0.0009, -0.045]
evaluation:
  test_rollouts: 100
  every_episodes: 50
stages:
  - name: middle_block
    delta: 0.9
    object: {condim: 6}     # the authors' push1/2/3.xml: the cube has condim 6 once obstacles stand
    obstacles:
      - {name: obstacle0, size_m: [0.20, 0.02, 0.10], pos_m: [0.15, 0.10], condim: 6}
      - {name: obstacle1, size_m: [0.20, 0.02, 0.10], pos_m: [-0.15, 0.10], condim: 6}
      - {name: obstacle2, size_m: [0.20, 0.02, 0.10], pos_m: [0.00, -0.10], condim: 6}
