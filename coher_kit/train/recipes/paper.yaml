# The paper's settings: every TrainConfig default, i.e. Table 2 of the COHER paper and the authors'
# code (erdiphd/COHER). For reproducing the paper's numbers.
summary: the COHER paper's Table 2 and the authors' code (every default), to reproduce the paper
result: >-
  push, coher: median 21,750 training episodes to pass all 4 stages, seeds 0-2 (3 of 3 passed;
  benchmarks/results/bench_sample_efficiency.json); the paper's COHER: 20,450 (40 seeds)
config: {}
