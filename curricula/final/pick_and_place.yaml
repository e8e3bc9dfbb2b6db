# yaml-language-server: $schema=../../schemas/curriculum.schema.json
# The final environment of the paper's PickAndPlace curriculum (curricula/pick_and_place.yaml, its
# last stage 'tall_wall') as a one-stage file: the input of `coher-kit curriculum generate`
# (docs/curriculum-generation.md) and of `coher-kit train --difficulty auto`.
name: pick_and_place_final
description: COHER PickAndPlace, the final stage only (paper Fig. 1, stage 4)
task: pick_and_place
robot: fetch
episode_steps: 100
distance_threshold_m: 0.05
table:
  size_m: [0.5, 0.7, 0.4]
object:
  half_size_m: 0.025
  mass_kg: 2.0
  region: {x_m: [-0.15, 0.15], y_m: [0.15, 0.35]}
goal:
  region: {x_m: [-0.20, 0.20], y_m: [-0.35, -0.15]}
  air_probability: 0.5
  air_height_m: [0.0, 0.45]
gripper:
  start_m: [0.0, 0.25, 0.16]
evaluation:
  test_rollouts: 100
  every_episodes: 50
stages:
  - name: tall_wall
    delta: 0.7
    obstacles:
      - {name: obstacle0, size_m: [0.20, 0.02, 0.50], pos_m: [0.15, 0.05, 0.25], condim: 6}
      - {name: obstacle1, size_m: [0.30, 0.02, 0.30], pos_m: [-0.10, 0.05, 0.15], condim: 6}
      - {name: obstacle2, size_m: [0.20, 0.02, 0.90], pos_m: [0.15, -0.10, 0.45], condim: 6}
