# Settings for sweeps that run one training per core (coher-kit sweep --workers = cores):
# one env copy and one torch thread per run, so parallel runs do not oversubscribe the CPU.
num_envs: 1
torch_threads: 1
