# The best settings measured on push: 3-step targets, half of each batch from the current stage's
# episodes, a training radius of 0.6 times the success radius, and (method coher) HGG's matched
# goals on the first stage only. The same learner for every method: with her, hgg or cher these
# settings on the last stage (coher_hgg_stages is COHER's own).
summary: >-
  the best measured settings: 3-step targets, half of each batch from the current stage, a 0.6x
  training radius, HGG's goals on the first stage (coher)
result: >-
  push, coher: median 8,950 training episodes to pass all 4 stages, seeds 0-19 (20 of 20 passed;
  run as method hgg with stage_shifts and hgg_stages [0], the same runs number for number, and
  with the normaliser fed o(t+3) before the fix of 2026-12-24;
  benchmarks/results/bench_sample_efficiency_n3s50r60hgg1*.json); the paper's COHER: 20,450
config:
  n_step: 3
  current_stage_share: 0.5
  reward_threshold_scale: 0.6
  coher_hgg_stages: [0]
tasks:
  # Pick-and-place: without demonstrations no run of these settings (nor of the paper's) learnt to
  # grasp; with them the learner picks the cube up. Demonstrations carried in a straight line on the
  # open table left the low wall at 0.00; recorded on each stage, carried over its walls, they do not
  # (docs/experiments/pick_and_place_demos.md). HGG's goals are left out: on a table where the cube
  # is never lifted they are table goals (docs/experiments/pick_and_place_grasp.md).
  pick_and_place:
    result: >-
      pick_and_place, coher, seed 10: every stage passed at 2,350 training episodes (800, 1,000,
      1,500, 2,350; the paper's median 18,800), one seed so far (docs/experiments/table1.md); with
      straight demonstrations of the open table instead, 0.00 on the low wall to 7,000
      (docs/experiments/pick_and_place_demos.md)
    config:
      demo_episodes: 100
      demo_stages: each
      coher_hgg_stages: []
