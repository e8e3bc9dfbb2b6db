# sweep_one_core_n3s50.yaml (3-step targets, half of each batch from the current stage) with the
# training reward's radius at 0.8 of the success radius (reward_threshold_scale: 0.8, so 4 cm for
# push's 5 cm; test success and promotion keep 5 cm). On the stage-1 plateau (test success
# 0.7-0.88) half of the failures of n3s50 seed 2's best policy stopped the cube 5.1-5.8 cm from the
# goal. Used by the sample-efficiency benchmark (the issue's goal: half the paper's median).
num_envs: 1
torch_threads: 1
parallel_grads: false
test_envs: 10
n_step: 3
current_stage_share: 0.5
reward_threshold_scale: 0.8
