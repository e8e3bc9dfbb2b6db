# sweep_one_core.yaml with both levers that cut the episodes per stage on push when used alone:
# 3-step targets (n_step: 3, as sweep_one_core_n3.yaml) and 40 gradient batches per episode (as
# sweep_one_core_b40.yaml; the authors' code uses 40 per cycle of 2 episodes, i.e. 20 per episode).
# Twice the compute per episode of the paper's settings. Used by the sample-efficiency benchmark to
# test whether the two compound toward the issue's goal (half the paper's median).
num_envs: 1
torch_threads: 1
parallel_grads: false
test_envs: 10
n_step: 3
batches_per_episode: 40
