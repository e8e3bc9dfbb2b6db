"""Stable-Baselines3's DDPG + HerReplayBuffer runs on the env unchanged."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from coher_kit.sim.env import StageEnv

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("curriculum, stage", [("push.yaml", 3), ("reach_wall.yaml", 1)])
def test_ddpg_her_runs_a_few_hundred_steps(curriculum, stage):
    import torch
    from stable_baselines3 import DDPG, HerReplayBuffer

    torch.set_num_threads(1)
    env = StageEnv(REPO / "curricula" / curriculum, stage=stage)
    steps = env.max_episode_steps
    model = DDPG(
        "MultiInputPolicy",
        env,
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs=dict(n_sampled_goal=4, goal_selection_strategy="future"),
        learning_starts=steps + 10,  # HER needs one finished episode before sampling
        batch_size=32,
        policy_kwargs=dict(net_arch=[32, 32]),
        seed=0,
        device="cpu",
    )
    model.learn(total_timesteps=3 * steps)
    assert model.num_timesteps == 3 * steps
    buf = model.replay_buffer
    assert buf.size() == 3 * steps
    # relabelled samples carry rewards our compute_reward gives for their goals
    batch = buf.sample(64)
    r = env.compute_reward(batch.next_observations["achieved_goal"].numpy(), batch.observations["desired_goal"].numpy(), {})
    np.testing.assert_array_equal(batch.rewards.numpy().ravel(), r)
    assert (r == 0).any()  # "future" goals the cube or gripper did reach
