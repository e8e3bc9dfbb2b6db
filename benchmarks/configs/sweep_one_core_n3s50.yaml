# sweep_one_core_n3.yaml with half of each batch drawn from the current stage's episodes
# (current_stage_share: 0.5; the paper and the authors' code draw every batch from the whole
# carried-over buffer). On stage 1 every episode is on the current stage, so a run is the n3 run
# of the same seed until its first shift: an n3 run's checkpoint at that shift can be forked into
# this arm (benchmarks/fork_run.py --set current_stage_share=0.5). Used by the sample-efficiency
# benchmark (the issue's goal: half the paper's median).
num_envs: 1
torch_threads: 1
parallel_grads: false
test_envs: 10
n_step: 3
current_stage_share: 0.5
