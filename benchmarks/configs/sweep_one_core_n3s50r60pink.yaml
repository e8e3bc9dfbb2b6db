# sweep_one_core_n3s50r60.yaml with pink action noise (noise_color: 1.0; Eberhard et al., "Pink
# noise is all you need: colored noise exploration in deep reinforcement learning", ICLR 2023):
# the Gaussian part of the exploration, N(0, 0.2) per step in the paper, is drawn as one 1/f
# sequence per episode and action dimension, with the same 0.2 per step. The random actions
# (random_eps 0.3) stay independent per step.
# Why: in r60's slowest seeds (6 and 7, stage 1 after 8,150 and 8,200 episodes) the policy
# rarely touched the cube for thousands of episodes (the cube moved in 26-32% of the episodes,
# against 100% at the end of a fast seed's stage 1). White noise around a policy that holds the
# gripper still averages out over an episode; pink noise drifts, so the gripper covers more of
# the table. Declared before any of its runs: the arm's result is the median of all ten seeds
# 0-9, run in that order, compared with r60's 10,250 and the goal of 10,225.
num_envs: 1
torch_threads: 1
parallel_grads: false
test_envs: 10
n_step: 3
current_stage_share: 0.5
reward_threshold_scale: 0.6
noise_color: 1.0
