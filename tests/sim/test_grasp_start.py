"""Training episodes that start with the cube grasped (reset option `grasped`, grasp_start_share)."""

from pathlib import Path

import numpy as np
import pytest

from coher_kit.sim.env import StageEnv
from coher_kit.train.config import TrainConfig
from coher_kit.train.envs import curriculum_task
from coher_kit.train.trainer import Trainer

REPO = Path(__file__).resolve().parents[2]
PICK = REPO / "curricula" / "pick_and_place.yaml"


@pytest.fixture(scope="module")
def pick_env():
    e = StageEnv(PICK, stage=0)
    yield e
    e.close()


@pytest.fixture(scope="module", params=["pick_and_place.yaml", "panda_pick_and_place.yaml"])
def any_pick_env(request):
    e = StageEnv(REPO / "curricula" / request.param, stage=0)
    yield e
    e.close()


def test_a_grasped_reset_holds_the_cube_when_lifted(any_pick_env):
    pick_env = any_pick_env  # Fetch and Panda: the same scripted grasp
    held = 0
    for seed in range(8):
        plain, _ = pick_env.reset(seed=seed)
        obs, _ = pick_env.reset(seed=seed, options={"grasped": True})
        start = obs["achieved_goal"].copy()
        # the cube where the task sampled it, the grip around it, the fingers closed on its 5 cm
        np.testing.assert_allclose(start[:2], plain["achieved_goal"][:2], atol=0.01)
        assert np.linalg.norm(obs["observation"][6:9]) < 0.01
        assert obs["observation"][9:11].sum() < 0.06  # fingers open: about 0.1
        for _ in range(10):
            obs, *_ = pick_env.step(np.array([0.0, 0.0, 1.0, -1.0]))
        held += obs["achieved_goal"][2] - start[2] > 0.05
    assert held == 8


def test_a_grasped_reset_counts_no_steps_and_draws_the_same_task(pick_env):
    a, _ = pick_env.reset(seed=3)
    b, _ = pick_env.reset(seed=3, options={"grasped": True})
    np.testing.assert_array_equal(a["desired_goal"], b["desired_goal"])
    for _ in range(pick_env.max_episode_steps - 1):
        *_, truncated, _ = pick_env.step(np.zeros(4))
        assert not truncated
    assert pick_env.step(np.zeros(4))[3]


def test_grasped_needs_free_fingers_and_a_bool():
    push = StageEnv(REPO / "curricula" / "push.yaml", stage=0)
    try:
        with pytest.raises(ValueError, match="needs task 'pick_and_place'"):
            push.reset(options={"grasped": True})
        push.reset(options={"grasped": False})
        with pytest.raises(ValueError, match="must be true or false"):
            push.reset(options={"grasped": "yes"})
    finally:
        push.close()


def test_the_trainer_starts_a_share_of_training_episodes_grasped():
    cfg = TrainConfig(hidden_sizes=(16, 16), batch_size=16, warmup_steps=10_000, batches_per_episode=1,
                      buffer_episodes=20, torch_threads=1, num_envs=1, max_episodes=12, seed=4,
                      grasp_start_share=0.5, eval_every_episodes=100)
    tr = Trainer(curriculum_task(PICK), cfg)
    try:
        tr.run()
        obs = tr.replay.obs[:12]
    finally:
        tr.close()
    gap = np.linalg.norm(obs[:, 0, 6:9], axis=1)  # cube relative to the grip at the first step
    grasped = gap < 0.01
    want = [bool(np.random.default_rng([4, 6, e]).random(1)[0] < 0.5) for e in range(12)]
    assert grasped.tolist() == want and 0 < sum(want) < 12
    assert np.all(gap[~grasped] > 0.05)


def _warmup_actions(collector: str, hold_steps: int, share: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """The actions and first observations of 12 warm-up episodes (random actions) with grasped starts."""
    cfg = TrainConfig(hidden_sizes=(16, 16), batch_size=16, warmup_steps=10_000, batches_per_episode=1,
                      buffer_episodes=20, torch_threads=1, num_envs=1, max_episodes=12, seed=4,
                      grasp_start_share=share, grasp_hold_steps=hold_steps, eval_every_episodes=100,
                      collector=collector, overlap_updates=collector == "process")
    tr = Trainer(curriculum_task(PICK), cfg)
    try:
        tr.run()
        return tr.replay.actions[:12].copy(), tr.replay.obs[:12, 0].copy()
    finally:
        tr.close()


@pytest.mark.parametrize("collector", ["thread", "process"])
def test_grasped_starts_keep_the_fingers_closed_for_the_hold_steps_only(collector):
    free, first = _warmup_actions(collector, 0)
    held, _ = _warmup_actions(collector, 5)
    grasped = np.linalg.norm(first[:, 6:9], axis=1) < 0.01
    assert 0 < grasped.sum() < 12
    # the grasped starts' first 5 finger commands are closed; nothing else changes: the random
    # actions are drawn as without the hold (same generator), whatever the env does after them
    assert np.all(held[grasped, :5, 3] == -1.0)
    assert np.all(free[grasped, :5, 3] != -1.0)
    want = free.copy()
    want[grasped, :5, 3] = -1.0
    np.testing.assert_array_equal(held, want)


def test_the_hold_needs_grasped_starts():
    with pytest.raises(ValueError, match=r"grasp_hold_steps \(10\) .* grasp_start_share is 0"):
        TrainConfig(grasp_hold_steps=10)
