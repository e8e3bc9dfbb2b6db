# pick-and-place with grasped training starts (docs/experiments/pick_and_place_grasp.md): the fast
# settings (n-step 3, half of each batch from the current stage, training radius 0.6x, HGG goals on
# the first stage only; run with --method hgg) on one core, with half of the training episodes
# starting from a scripted grasp.
num_envs: 1
torch_threads: 1
parallel_grads: false
test_envs: 10
n_step: 3
current_stage_share: 0.5
reward_threshold_scale: 0.6
stage_shifts: true
hgg_stages: [0]
grasp_start_share: 0.5
