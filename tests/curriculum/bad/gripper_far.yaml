# a gripper start no table is near (a typo of exponents)
# yaml-language-server: $schema=../schemas/curriculum.schema.json
# Small demo curriculum written for coher-kit (not from the paper): the Fetch gripper reaches goals
# in the air behind a wall it has to go over or around. Two short stages that DDPG+HER passes in
# minutes on a laptop CPU; used by the tests and the README's first command.
# Gripper start: Fetch's reach set-up target (gymnasium-robotics fetch_env.py), in the table frame.
name: reach_wall
description: Reach over a wall (demo, trains in minutes on a CPU)
task: reach
robot: fetch
episode_steps: 50
distance_threshold_m: 0.05
table:
  size_m: [0.5, 0.7, 0.4]
goal:
  region: {x_m: [-0.10, 0.15], y_m: [0.14, 0.26], z_m: [0.05, 0.25]}
gripper:
  start_m: [1.0e+308, -1.0e+308, 1.0e+308]
evaluation:
  test_rollouts: 20
  every_episodes: 10
stages:
  - name: open
    delta: 0.9
    obstacles: []
  - name: wall
    delta: 0.8
    add:
      - {name: wall, size_m: [0.20, 0.02, 0.20], pos_m: [0.05, 0.08]}
