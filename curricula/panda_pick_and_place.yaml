# yaml-language-server: $schema=../schemas/curriculum.schema.json
# PickAndPlace curriculum of the COHER paper (Fig. 1). Obstacle sizes are the paper's text; centres,
# sampling regions and gripper start come from the authors' Franka scene (github.com/erdiphd/COHER),
# moved from the Franka base frame to the table frame (table frame = Franka base - (0.40, 0, 0)).
# delta = 0.7 as in the paper (the authors' params file has 0.9). The stages of pick_and_place.yaml
# on the robot the authors trained, a Franka Panda, mounted where they had it: its base 0.40 m
# behind the table centre on the table-top plane, so the compiled scenes are in the Panda base frame
# and their walls sit at the paper's base-frame centres (0.55, 0.05, 0.25), (0.30, 0.05, 0.15),
# (0.55, -0.10, 0.45). The authors' Franka scene has the same 2 kg cube.
name: panda_pick_and_place
description: COHER PickAndPlace on the Franka Panda, four stages (paper Fig. 1)
task: pick_and_place
robot: panda
episode_steps: 100
distance_threshold_m: 0.05
table:
  size_m: [0.5, 0.7, 0.4]
object:
  half_size_m: 0.025
  mass_kg: 2.0
  region: {x_m: [-0.15, 0.15], y_m: [0.15, 0.35]}
  # the authors' Franka XMLs: the cube keeps condim 3, the obstacles have condim="6"
goal:
  region: {x_m: [-0.20, 0.20], y_m: [-0.35, -0.15]}
  air_probability: 0.5        # half of the goals are lifted by U(0, 0.45) m
  air_height_m: [0.0, 0.45]
gripper:
  start_m: [0.0, 0.25, 0.16]  # authors: (0.40, 0.25, 0.16) in the Franka base frame, above the cube area
evaluation:
  test_rollouts: 100
  every_episodes: 50
stages:
  - name: open_table
    delta: 0.7
    obstacles: []
  - name: high_wall           # 0.5 m tall, beyond the cube area
    delta: 0.7
    add:
      - {name: obstacle0, size_m: [0.20, 0.02, 0.50], pos_m: [0.15, 0.05, 0.25], condim: 6}
  - name: low_wall            # closes the wall across the table; the low part is 0.3 m
    delta: 0.7
    add:
      - {name: obstacle1, size_m: [0.30, 0.02, 0.30], pos_m: [-0.10, 0.05, 0.15], condim: 6}
  - name: tall_wall           # 0.9 m, in front of the goal area
    delta: 0.7
    add:
      - {name: obstacle2, size_m: [0.20, 0.02, 0.90], pos_m: [0.15, -0.10, 0.45], condim: 6}
