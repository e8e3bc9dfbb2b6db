# sweep_one_core_n3s50r60hgg.yaml with HGG's goals on stage 1 (the open table) only: run with
# `--methods hgg`. From the first shift on, the training episodes get the stage's own goals, as in
# r60 (sweep_one_core_n3s50r60.yaml, plain COHER).
# Why: in r60hgg, HGG shortened stage 1 (seeds 0 and 2 passed it after 2,300 and 2,000 episodes;
# r60's ten seeds took 3,250-8,200, median 4,625), but the later stages took longer than r60's
# (seed 0: 850 / 1,500 / 4,900 episodes on stages 2 / 3 / 4, seed 1: 1,100 / 1,600 / more than
# 4,250; r60's medians 950 / 850 / 3,200; benchmarks/stage_breakdown.py). A likely reason, not
# measured: HGG matches intermediate goals by straight-line distance, which the blocks mislead.
# How the runs are made: with hgg_stages [0], a run is the r60hgg run of the same seed until its
# first shift, number for number (tests/methods/test_hgg_stages.py checks this on stage 0). So a
# seed whose r60hgg run has passed stage 1 starts as a fork of it at its first-shift checkpoint
# (python benchmarks/fork_run.py SRC DEST --checkpoint ckpt_<first shift> --set hgg_stages=[0];
# the fork's events and the results file record it), continued with the benchmark command; any
# other seed is a fresh run. Declared (session 29) for seeds 0-9 before any stage-2 episode of
# this arm was played, with r60hgg's seeds 0-2 already seen on stage 1 (they are this arm's
# stage 1 too); all ten count: the arm's result is their median, compared with r60's 10,250, the
# goal 10,225 and r60hgg.
# Held-out check, declared in session 32 after all ten of seeds 0-9 had been seen (nine passed, the
# tenth running): seeds 10-19 with this file unchanged, fresh runs, same runs-root, collected with
# `--seeds 10-19 --collect --out benchmarks/results/bench_sample_efficiency_n3s50r60hgg1_heldout.json`.
# All ten count; their median is compared with seeds 0-9's and with the goal 10,225.
num_envs: 1
torch_threads: 1
parallel_grads: false
test_envs: 10
n_step: 3
current_stage_share: 0.5
reward_threshold_scale: 0.6
stage_shifts: true
hgg_stages: [0]
