# Settings for sweeps that run one training per core (coher-kit sweep --workers = cores):
# one env copy, one torch thread and one gradient thread per run, so parallel runs do not
# oversubscribe the CPU; the test rollouts play on 10 copies in the run's process, one batched
# policy call per step.
num_envs: 1
torch_threads: 1
parallel_grads: false
test_envs: 10
