# yaml-language-server: $schema=../schemas/curriculum.schema.json
# FetchPush curriculum of the COHER paper (Fig. 2). Obstacle centres and sizes, sampling regions and
# delta come from the paper and the authors' XML (github.com/erdiphd/COHER), converted to the table
# frame (Fetch world = table frame + (1.30, 0.75, 0.40)); see the README's "Where the numbers come from".
# The stages of push.yaml on a Franka Panda mounted as in the authors' pick-and-place set-up (base
# 0.40 m behind the table centre on the table-top plane); only the robot and its start differ.
name: panda_push
description: COHER FetchPush's four stages (paper Fig. 2) on the Franka Panda
task: push
robot: panda
episode_steps: 100          # paper Table 2 (T = 100); gymnasium's FetchPush-v4 uses 50
distance_threshold_m: 0.05
table:
  size_m: [0.5, 0.7, 0.4]   # Fetch table0: half-size (0.25, 0.35, 0.2)
object:
  half_size_m: 0.025
  mass_kg: 2.0
  condim: 3                 # authors' default_push_env.xml (stage 1): the cube has condim="3"
  region: {x_m: [-0.15, 0.15], y_m: [0.15, 0.35]}     # yellow area
goal:
  region: {x_m: [-0.20, 0.20], y_m: [-0.35, -0.15]}   # blue area, on the table
  air_probability: 0.0
gripper:
  # where Fetch's push gripper comes to rest (table frame (0.063, -0.001, 0.016)) with the closed Panda
  # fingertips just above the table top: the grip site is 0.035 m above them
  start_m: [0.063, -0.001, 0.04]
evaluation:
  test_rollouts: 100
  every_episodes: 50
stages:
  - name: open_table
    delta: 0.9
    obstacles: []
  - name: far_wall
    delta: 0.9
    object: {condim: 6}     # authors' push1/2/3.xml (stages 2-4): the cube and every obstacle have condim="6"
    add:
      - {name: obstacle0, size_m: [0.20, 0.02, 0.10], pos_m: [0.15, 0.10], condim: 6}
  - name: ten_cm_gap
    delta: 0.9
    add:
      - {name: obstacle1, size_m: [0.20, 0.02, 0.10], pos_m: [-0.15, 0.10], condim: 6}
  - name: middle_block
    delta: 0.9
    add:
      - {name: obstacle2, size_m: [0.20, 0.02, 0.10], pos_m: [0.00, -0.10], condim: 6}
