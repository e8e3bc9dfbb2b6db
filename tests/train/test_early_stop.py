"""Early-stopped evaluation: the test rollouts end once promotion is certain or out of reach, with
the decisions, shifts and training numbers of playing all of them."""

import numpy as np
import pytest

from coher_kit.train.config import TrainConfig
from coher_kit.train.envs import TrainTask
from coher_kit.train.toy import PointGoalEnv
from coher_kit.train.trainer import EvalOutcome, Trainer

FAST = dict(hidden_sizes=(16, 16), batch_size=32, warmup_steps=50, batches_per_episode=1,
            buffer_episodes=100, torch_threads=1)
TRAINING = ("episodes", "stage", "critic_loss", "actor_loss", "q_mean", "goal_moved_share", "goal_shift", "updates")


class CoinEnv(PointGoalEnv):
    """The toy point task whose success is a property of the task alone: the goal's y above a
    stage's line (about half of the goals on stage 0, a third on stage 1). An evaluation's success
    rate then says which tasks it played, and both outcomes of promotion happen often."""

    LINE = (0.0, 0.1)

    def __init__(self):
        super().__init__(episode_steps=5)

    def step(self, action):
        obs, reward, terminated, truncated, info = super().step(action)
        info["is_success"] = float(self._goal[1] > self.LINE[self.stage])
        return obs, reward, terminated, truncated, info


def coin_task() -> TrainTask:
    return TrainTask(name="coin", make_env=CoinEnv, episode_steps=5, stage_names=("a", "b"),
                     stage_deltas=(0.5, 0.5), eval_every_episodes=2, test_rollouts=20, energy_dt_s=1.0)


def train(**kw):
    tr = Trainer(coin_task(), TrainConfig(**FAST, num_envs=1, max_episodes=80, seed=11, **kw))
    try:
        return tr.run()
    finally:
        tr.close()


@pytest.mark.parametrize("test_envs", [4, None])
def test_early_stopped_evaluations_decide_as_playing_them_all(test_envs):
    early, full = train(eval_early_stop=True, test_envs=test_envs), train(eval_early_stop=False, test_envs=test_envs)
    assert [s.episodes for s in early.shifts] == [s.episodes for s in full.shifts]
    assert [(s.from_stage, s.to_stage) for s in early.shifts] == [(0, 1), (1, None)]
    assert [(s.from_stage, s.to_stage) for s in full.shifts] == [(0, 1), (1, None)]
    assert [{k: m[k] for k in TRAINING} for m in early.metrics] == [{k: m[k] for k in TRAINING} for m in full.metrics]
    assert all(m["test_played"] == 20 for m in full.metrics)
    # the same tasks: the full rate lies within the early bounds, on the side of delta that was decided
    for e, f in zip(early.metrics, full.metrics):
        assert e["success_lo"] <= f["success"] <= e["success_hi"], (e, f)
        assert (e["success_lo"] >= 0.5) == (f["success"] >= 0.5)
    stopped = [e for e in early.metrics if e["test_played"] < 20]
    assert any(e["success_lo"] >= 0.5 for e in stopped) and any(e["success_hi"] < 0.5 for e in stopped)
    assert sum(e["test_played"] for e in early.metrics) < sum(f["test_played"] for f in full.metrics)


def test_evaluation_tasks_depend_on_the_evaluation_number_only():
    # the training tasks never depend on the evaluations: more test rollouts per evaluation leave
    # the training numbers as they were (with the stream seeding of older runs they do not)
    few = train(eval_early_stop=False, test_envs=None)
    tr = Trainer(coin_task(), TrainConfig(**FAST, num_envs=1, max_episodes=80, seed=11, eval_early_stop=False,
                                          test_rollouts=28))
    try:
        more = tr.run()
    finally:
        tr.close()
    assert [m["critic_loss"] for m in more.metrics[:5]] == [m["critic_loss"] for m in few.metrics[:5]]
    assert [m["success"] for m in more.metrics] != [m["success"] for m in few.metrics]


def test_stream_seeding_plays_the_evaluations_on_the_training_stream():
    a = train(eval_early_stop=False, test_envs=None, test_seeding="stream")
    b = train(eval_early_stop=False, test_envs=None)
    # the same training tasks until the first evaluation, other ones after it
    assert a.metrics[0]["goal_shift"] == b.metrics[0]["goal_shift"]
    assert [m["goal_shift"] for m in a.metrics] != [m["goal_shift"] for m in b.metrics]


@pytest.mark.parametrize(("successes", "played", "decision", "lo", "hi", "decisive"), [
    (10, 12, True, 0.5, 0.9, 0.5), (3, 14, False, 0.15, 0.45, 0.45), (9, 20, None, 0.45, 0.45, 0.45)])
def test_an_outcome_reports_its_bounds(successes, played, decision, lo, hi, decisive):
    out = EvalOutcome(successes / played, played, successes, 20, decision)
    assert (out.lower(), out.upper(), out.decisive()) == pytest.approx((lo, hi, decisive))
    assert np.isclose(out.success, successes / played)
