# sweep_one_core_n3s50r60.yaml with HGG's intermediate goals (Ren et al. 2019) through COHER's
# stages: run with `--methods hgg` (stage_shifts: true keeps the curriculum's shifts; test
# success and promotion are on the stage's own goals, as for coher).
# Why: on stage 1 the goal region lies about 50 cm from the cube's, on the far side of the
# gripper; through r60's plateau the pushes that happen mostly go away from the goal
# (benchmarks/push_contacts.py, docs/results.md). HGG gives each training episode a goal matched
# between what has been achieved and the stage's goals, so the early pushes have goals they can
# reach. How the arm came about: seeds 0 and 1 were first run as a screen (session 28) and seen
# on stage 1 before this file was written (seed 0 passed it after 2,300 episodes; seed 1 was
# still at 0.0 after 2,650, with the cube moving in under 2% of its episodes from 500 to 2,000).
# Both count: the arm's result is the median of all ten seeds 0-9, compared with r60's 10,250
# and the goal of 10,225.
num_envs: 1
torch_threads: 1
parallel_grads: false
test_envs: 10
n_step: 3
current_stage_share: 0.5
reward_threshold_scale: 0.6
stage_shifts: true
