# sweep_one_core.yaml with twice the gradient batches per training episode (40 instead of the
# authors' 20): more learning per collected episode, about twice the compute per episode.
# Used by the sample-efficiency benchmark to test whether more updates per episode cut the
# episodes needed (the issue's goal: half the paper's median).
num_envs: 1
torch_threads: 1
parallel_grads: false
test_envs: 10
batches_per_episode: 40
