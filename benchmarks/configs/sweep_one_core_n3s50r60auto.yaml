# The `fast` learner (n3s50r60: 3-step targets, half of each batch from the current stage, a 3 cm
# training radius) with the continuous difficulty of `train --difficulty auto` on the last stage
# (coher_kit/train/difficulty.py), one run per core. Without HGG's goals: in this version they
# cannot be limited to s = 0 the way `hgg_stages: [0]` limits them to the open table
# (docs/experiments/generated_curricula.md, arm C).
num_envs: 1
torch_threads: 1
parallel_grads: false
test_envs: 10
n_step: 3
current_stage_share: 0.5
reward_threshold_scale: 0.6
difficulty: auto
