# sweep_one_core.yaml with 3-step targets (n_step: 3; the paper and the authors' code use 1-step):
# the same data and compute per episode, targets that look three steps ahead. Used by the
# sample-efficiency benchmark to test whether n-step HER cuts the episodes needed (the issue's
# goal: half the paper's median).
num_envs: 1
torch_threads: 1
parallel_grads: false
test_envs: 10
n_step: 3
