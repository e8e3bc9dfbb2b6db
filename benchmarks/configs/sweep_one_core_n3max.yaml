# sweep_one_core_n3.yaml with n_step_max: each target is the larger of the 3-step and the 1-step
# one (the 3-step return of the exploring behaviour is a lower bound of Q* on deterministic
# dynamics). Session 8: with plain 3-step targets seed 0 climbed on stage 1 from about 2,850
# episodes (1-step: about 6,000) but stayed at about 0.8 test success, under the 0.9 to pass.
num_envs: 1
torch_threads: 1
parallel_grads: false
test_envs: 10
n_step: 3
n_step_max: true
