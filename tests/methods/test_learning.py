"""Each goal-selection plug-in learns: HGG and CHER solve the demo curriculum's open stage."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from coher_kit.train.api import evaluate_run, prepare_training

ROOT = Path(__file__).resolve().parents[2]
SETTINGS = ROOT / "tests" / "train" / "fixtures" / "learn.yaml"


@pytest.fixture(scope="module")
def open_stage(tmp_path_factory) -> Path:
    """reach_wall.yaml with only its first (no-obstacle) stage."""
    doc = yaml.safe_load((ROOT / "curricula" / "reach_wall.yaml").read_text())
    doc["name"] = "reach_open"
    doc["stages"] = doc["stages"][:1]
    path = tmp_path_factory.mktemp("cur") / "reach_open.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


@pytest.mark.slow
@pytest.mark.parametrize("method", ["hgg", "cher"])
def test_method_learns_the_open_stage(method, open_stage, tmp_path):
    trainer = prepare_training(open_stage, method=method, run_dir=tmp_path / "run", config=SETTINGS, max_episodes=300)
    try:
        result = trainer.run()
        if method == "hgg":
            assert trainer.goals.pool.count > 0  # trajectories entered the pool and were matched
        else:
            assert trainer.batches.step == trainer.agent.updates  # every batch went through CHER
    finally:
        trainer.close()
    assert result.solved, result.metrics[-5:]
    # the saved policy on 20 tasks the run never drew (another seed): an untrained one reaches none;
    # the run passed on 20 rollouts at >= 0.9
    assert evaluate_run(tmp_path / "run", stage=0, episodes=20, seed=777)["success"] >= 0.7


def test_hgg_explores_towards_matched_goals(open_stage, tmp_path):
    """The episodes' desired goals are HGG's (noisy) intermediate goals, not the env's samples."""
    trainer = prepare_training(open_stage, method="hgg", run_dir=tmp_path / "run", config=SETTINGS, max_episodes=4)
    try:
        queued = list(trainer.goals.options(2))
        trainer.goals.queue.extendleft(reversed(queued))  # put them back for the next round
        trainer._train_round()
        stored = trainer.replay.g[:2, 0]
    finally:
        trainer.close()
    assert np.allclose(stored, np.array([q["goal"] for q in queued]), atol=1e-6)


def test_hgg_refuses_an_env_without_task_options(tmp_path):
    from coher_kit.train.config import build_config
    from coher_kit.train.envs import toy_task
    from coher_kit.train.trainer import Trainer

    with pytest.raises(ValueError, match="method hgg needs an env whose reset accepts options 'goal'"):
        Trainer(toy_task(), build_config({"method": "hgg", "num_envs": 1}))


def test_hgg_pool_survives_a_resume(open_stage, tmp_path):
    run = tmp_path / "run"
    trainer = prepare_training(open_stage, method="hgg", run_dir=run, config=SETTINGS, max_episodes=4)
    try:
        trainer.run()
        pool = trainer.goals.pool.count
        queue = list(trainer.goals.queue)
    finally:
        trainer.close()
    assert pool > 0
    again = prepare_training(open_stage, method="hgg", run_dir=run, config=SETTINGS, max_episodes=6, resume=True)
    try:
        assert again.goals.pool.count == pool and list(again.goals.queue) == queue
    finally:
        again.close()


def test_task_options_fall_back_when_the_goal_touches_an_obstacle():
    from coher_kit.frames import table_to_fetch_world
    from coher_kit.methods.plugins import TaskOptions
    from coher_kit.sim.env import StageEnv

    env = TaskOptions(StageEnv(ROOT / "curricula" / "push.yaml", stage=3))
    inside = table_to_fetch_world((0.0, -0.10, 0.05)).tolist()  # centre of obstacle2
    start = table_to_fetch_world((0.0, 0.25, 0.0))[:2].tolist()
    free = table_to_fetch_world((0.1, -0.25, 0.025)).tolist()
    env.pending_options = {"object_pos": start, "goal": inside, "fallback_goal": free}
    obs, _ = env.reset(seed=0)
    assert np.allclose(obs["desired_goal"], free) and np.allclose(obs["achieved_goal"][:2], start)
    env.pending_options = {"object_pos": start, "goal": inside, "fallback_goal": inside}
    obs, _ = env.reset(seed=0)  # both refused: the env's own goal for the same start
    assert not np.allclose(obs["desired_goal"], inside) and np.allclose(obs["achieved_goal"][:2], start)
    assert env.pending_options is None  # used once
