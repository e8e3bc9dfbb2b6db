# sweep_one_core_n3s50.yaml (3-step targets, half of each batch from the current stage) with 40
# gradient batches per episode instead of 20 (as sweep_one_core_b40.yaml, which cut the episodes
# through stage 1 by 24% with 1-step targets on seed 0). Twice the update compute per episode.
# Used by the sample-efficiency benchmark: stage 1 (5,150-7,000 episodes with n3s50, where the
# share cannot act) is what stands between n3s50 and the issue's goal (half the paper's median).
num_envs: 1
torch_threads: 1
parallel_grads: false
test_envs: 10
n_step: 3
current_stage_share: 0.5
batches_per_episode: 40
