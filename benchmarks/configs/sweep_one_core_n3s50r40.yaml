# sweep_one_core_n3s50r60.yaml with the training reward's radius at 0.4 of the success radius
# (reward_threshold_scale: 0.4, so 2 cm for push's 5 cm; test success and promotion keep 5 cm).
# Why: stage 1 (the open table) is half of r60's episodes and most of their spread
# (benchmarks/stage_breakdown.py: r60 stage-1 median 4,625 of a ten-seed median total of 10,250),
# and the training radius is the one setting that has shortened stage 1 so far (n3s50 mean 6,283
# at radius 1.0; r80 4,217 over its first 3 seeds; r60 mean 5,165 over ten seeds). Through the
# plateau (test success 0.0 for thousands of episodes) the cube moves in about a third of the
# episodes, mostly by a few centimetres; a relabelled goal teaches that an action mattered only
# where the cube moved farther than the training radius, so a 2 cm radius makes more of those
# small pushes informative. Pink noise (more table coverage) gave no gain.
# Declared before any of its runs: the arm's result is the median of all ten seeds 0-9, run in
# that order, compared with r60's 10,250 and the goal of 10,225.
num_envs: 1
torch_threads: 1
parallel_grads: false
test_envs: 10
n_step: 3
current_stage_share: 0.5
reward_threshold_scale: 0.4
