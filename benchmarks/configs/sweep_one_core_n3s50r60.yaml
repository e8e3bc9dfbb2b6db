# sweep_one_core_n3s50r80.yaml with the training reward's radius at 0.6 of the success radius
# (reward_threshold_scale: 0.6, so 3 cm for push's 5 cm; test success and promotion keep 5 cm).
# Why: on stage 1 a relabelled goal teaches something only where the cube moved farther than the
# training radius between the step and the goal's step; a smaller radius makes more of the early
# episodes (small, accidental pushes) informative. r80 shortened stage 1 from n3s50's 6,283 to
# 4,217 episodes (mean of 3 seeds). Used by the sample-efficiency benchmark.
num_envs: 1
torch_threads: 1
parallel_grads: false
test_envs: 10
n_step: 3
current_stage_share: 0.5
reward_threshold_scale: 0.6
