"""The goal-movement columns of the metrics: which training episodes moved the achieved goal."""

import math

import numpy as np

from coher_kit.train.config import TrainConfig
from coher_kit.train.envs import toy_task
from coher_kit.train.replay import scaled_threshold
from coher_kit.train.rundir import METRIC_FIELDS
from coher_kit.train.toy import PointGoalEnv
from coher_kit.train.trainer import Trainer, _GoalMoves


def _episode(*offsets_x):
    """An achieved-goal path [T + 1, 3] from (1, 0, 0.4), x offsets per step."""
    ag = np.tile(np.array([1.0, 0.0, 0.4]), (len(offsets_x), 1))
    ag[:, 0] += np.asarray(offsets_x)
    return ag


def test_an_episode_moved_its_goal_when_it_left_the_training_radius_at_any_step():
    reward = PointGoalEnv(distance_threshold=0.05).compute_reward
    ag = np.stack([_episode(0, 0.01, 0.04, 0.0),       # never farther than 5 cm: still
                   _episode(0, 0.03, 0.06, 0.02),      # 6 cm once, back to 2 cm: moved, ends 2 cm away
                   _episode(0, 0.1, 0.2, 0.3)])        # pushed 30 cm
    m = _GoalMoves()
    m.add(ag, reward)
    assert (m.episodes, m.moved) == (3, 2)
    row = m.row()
    assert row["goal_moved_share"] == round(2 / 3, 4)
    assert math.isclose(row["goal_shift"], (0.0 + 0.02 + 0.3) / 3, abs_tol=1e-5)
    # the training reward's radius decides: at 0.6 x 5 cm = 3 cm the first episode (4 cm) moved too
    scaled = _GoalMoves()
    scaled.add(ag, scaled_threshold(reward, 0.6))
    assert scaled.moved == 3
    assert math.isnan(_GoalMoves().row()["goal_moved_share"])  # no episodes: nothing to say


def test_the_trainer_counts_each_evaluation_window_with_the_training_radius():
    # recomputed from the episodes the replay holds, in the order they were played: 4 per window,
    # "moved" = farther than 0.6 x the toy's 0.1 radius from the start at some step
    assert {"goal_moved_share", "goal_shift"} <= set(METRIC_FIELDS)
    cfg = TrainConfig(hidden_sizes=(32, 32), batch_size=64, warmup_steps=100, batches_per_episode=2,
                      buffer_episodes=200, torch_threads=1, max_episodes=12, num_envs=1, reward_threshold_scale=0.6)
    tr = Trainer(toy_task(eval_every=4, test_rollouts=2), cfg)
    try:
        res = tr.run()
        ag = tr.replay.ag[:12].astype(np.float64)
    finally:
        tr.close()
    dist = np.linalg.norm(ag - ag[:, :1], axis=-1)  # [episode, step]
    moved = (dist > 0.06).any(axis=1)
    shift = dist[:, -1]
    assert [m["episodes"] for m in res.metrics] == [4, 8, 12]
    for w, m in enumerate(res.metrics):
        assert m["goal_moved_share"] == moved[4 * w: 4 * w + 4].mean()
        assert math.isclose(m["goal_shift"], shift[4 * w: 4 * w + 4].mean(), abs_tol=1e-5)
    # the first window is warm-up (uniform random actions): they move the point; the trained
    # policy after it is another behaviour, so the windows need not agree
    assert res.metrics[0]["goal_moved_share"] > 0
