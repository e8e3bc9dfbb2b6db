"""Rollout policies: random by default, a trained coher-kit actor through `--policy RUN`."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from coher_kit.preview.policy import PolicyError, RandomPolicy, TrainedPolicy, load_policy
from coher_kit.preview.server import PreviewServer
from coher_kit.train.networks import Actor
from coher_kit.train.normalizer import RunningNormalizer
from tests.preview.browser import free_port

REPO = Path(__file__).resolve().parents[2]
REACH = REPO / "curricula" / "reach_wall.yaml"


def write_run(root: Path, obs_dim: int, goal_dim: int = 3, act_dim: int = 4) -> Actor:
    """A run directory holding policy_final.pt in the trainer's format (Trainer._policy_file)."""
    torch.manual_seed(0)
    actor = Actor(obs_dim + goal_dim, act_dim, (16, 16))
    norm = RunningNormalizer(obs_dim + goal_dim)
    norm.update(np.random.default_rng(0).normal(1.0, 0.3, (64, obs_dim + goal_dim)))
    root.mkdir(parents=True)
    torch.save({"format": 1, "task": "reach_wall", "stage": 1, "success": 0.5, "episodes": 10,
                "obs_dims": [obs_dim, goal_dim, act_dim], "hidden_sizes": [16, 16],
                "actor": actor.state_dict(), "normalizer": norm.state_dict()}, root / "policy_final.pt")
    return actor


def test_random_policy_is_seeded_and_in_range():
    a = [RandomPolicy(seed=3).act({}) for _ in range(2)]
    np.testing.assert_array_equal(a[0], a[1])
    assert a[0].shape == (4,) and np.all(np.abs(a[0]) <= 1)


def test_trained_policy_is_the_normalised_actor(tmp_path):
    actor = write_run(tmp_path / "run", obs_dim=10)
    policy = load_policy(tmp_path / "run")
    assert isinstance(policy, TrainedPolicy) and policy.stage == 1
    obs = {"observation": np.linspace(0, 1, 10), "desired_goal": np.array([1.3, 0.9, 0.6])}
    norm = RunningNormalizer(13)
    norm.load_state_dict(torch.load(tmp_path / "run" / "policy_final.pt", weights_only=False)["normalizer"])
    x = norm.normalize(np.concatenate([obs["observation"], obs["desired_goal"]]))
    with torch.no_grad():
        expected = actor(torch.as_tensor(x[None])).numpy()[0]
    np.testing.assert_allclose(policy.act(obs), expected, rtol=1e-6)


def test_policy_plays_the_rollout(tmp_path):
    write_run(tmp_path / "run", obs_dim=10)
    s = PreviewServer(REACH, port=free_port(), poll_s=None, policy=load_policy(tmp_path / "run"))
    try:
        assert s.gui_rollout.label == "play rollout (policy)"
        s.start_rollout().join(timeout=30)
        assert s.gui_task_info.content.startswith("rollout (seed 1) of stage 0: 50 steps")
    finally:
        s.stop()


def test_policy_of_another_task_is_refused(tmp_path):
    write_run(tmp_path / "push_run", obs_dim=25)  # push observations on the reach curriculum
    with pytest.raises(PolicyError, match="trained on observations of size 25 .* env gives 10"):
        PreviewServer(REACH, port=free_port(), poll_s=None, policy=load_policy(tmp_path / "push_run"))


def test_missing_or_foreign_policy_files(tmp_path):
    with pytest.raises(PolicyError, match="no policy_final.pt or policy_best.pt"):
        load_policy(tmp_path / "nothing")
    (tmp_path / "odd").mkdir()
    torch.save({"something": 1}, tmp_path / "odd" / "policy_best.pt")
    with pytest.raises(PolicyError, match="not a coher-kit policy file"):
        load_policy(tmp_path / "odd")
