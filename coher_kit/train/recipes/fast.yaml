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
      pick_and_place, coher: every stage passed at 2,350 / 2,350 / 2,450 training episodes, seeds
      10-12 (median 2,350; the paper's median 18,800; docs/experiments/table1.md); with
      straight demonstrations of the open table instead, 0.00 on the low wall to 7,000
      (docs/experiments/pick_and_place_demos.md)
    config:
      demo_episodes: 100
      demo_stages: each
      coher_hgg_stages: []
    robots:
      # On the Panda the Q-filter kept the cloning to 0.21-0.25 of the demonstrated actions while its
      # critic rated later, worse actors above better ones: seed 10 sat on the tall wall for 6,400
      # episodes and got worse; forked at the shift with every demonstrated action cloned, it passed
      # the tall wall 200 episodes later (docs/experiments/panda_pick_and_place.md).
      panda:
        result: >-
          panda_pick_and_place, coher, seed 10 forked at its shift to the tall wall: passed it at
          2,000 episodes; with the Q-filter no pass in 6,400 (docs/experiments/panda_pick_and_place.md)
        config:
          q_filter: false
