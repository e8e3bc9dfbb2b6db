"""hgg_stages: HGG's goals on some stages of a curriculum run only, the stage's own goals elsewhere."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from coher_kit.train.config import ConfigError, TrainConfig, build_config
from coher_kit.train.envs import curriculum_task
from coher_kit.train.trainer import EvalOutcome, Trainer

REACH_WALL = Path(__file__).resolve().parents[2] / "curricula" / "reach_wall.yaml"  # stages 0 (open), 1 (wall)
FAST = dict(hidden_sizes=(32, 32), batch_size=64, warmup_steps=50, batches_per_episode=4, buffer_episodes=200,
            torch_threads=1, max_episodes=8, seed=3, method="hgg", stage_shifts=True, num_envs=1,
            eval_every_episodes=4, test_rollouts=2, hgg_goals_per_cycle=4, hgg_pool_size=20)


def numbers(cfg: TrainConfig) -> list[dict]:
    tr = Trainer(curriculum_task(REACH_WALL), cfg)
    try:
        res = tr.run()
        assert tr.state.stage == 0  # the comparison below is about stage 0 only
    finally:
        tr.close()
    return [{k: v for k, v in m.items() if k not in ("wall_s", "episodes_per_s")} for m in res.metrics]


def test_a_run_on_a_listed_stage_is_the_run_without_the_option():
    """What lets a fork at the first shift of an hgg run stand for a run with hgg_stages [0] from
    the start: on a listed stage nothing differs, and the option does change an unlisted one."""
    plain = numbers(TrainConfig(**FAST))
    assert numbers(TrainConfig(**FAST, hgg_stages=(0,))) == plain
    assert numbers(TrainConfig(**FAST, hgg_stages=(1,))) != plain


def test_unlisted_stages_train_on_the_stages_own_goals():
    tr = Trainer(curriculum_task(REACH_WALL), TrainConfig(**FAST, hgg_stages=(1,)))
    try:
        queued = list(tr.goals.options(1))
        tr.goals.queue.extendleft(reversed(queued))  # what a listed stage would use next
        before = list(tr.goals.queue)
        tr._train_round()
        stored = tr.replay.g[0, 0]
        assert list(tr.goals.queue) == before  # not consumed on stage 0
        assert tr.goals.pool.count == 1  # HGG still watches the episode
        assert not np.allclose(stored, queued[0]["goal"], atol=1e-3)
        assert tr._hgg_goals_now() is False
        tr.state = dataclasses.replace(tr.state, stage=1)
        assert tr._hgg_goals_now() is True
    finally:
        tr.close()


@pytest.mark.parametrize("values, message", [
    ({"method": "coher", "hgg_stages": [0]}, "hgg_stages: is for method hgg (this run's method is coher); method "
     "coher takes coher_hgg_stages"),
    ({"method": "coher", "coher_hgg_stages": [1, 1]}, "coher_hgg_stages: must be distinct stage numbers from 0"),
    ({"method": "hgg", "hgg_pool_size": 10, "hgg_goals_per_cycle": 50},
     "hgg_pool_size (10) is smaller than hgg_goals_per_cycle (50): HGG matches each goal of a cycle to a distinct "
     "trajectory of the pool"),
    ({"method": "hgg", "hgg_stages": []}, "hgg_stages: must name at least one stage"),
    ({"method": "hgg", "hgg_stages": [0, 0]}, "hgg_stages: must be distinct stage numbers from 0, got [0, 0]"),
    ({"method": "hgg", "hgg_stages": [-1]}, "hgg_stages: must be distinct stage numbers from 0, got [-1]"),
])
def test_bad_hgg_stages_are_refused_by_the_config(values, message):
    with pytest.raises(ConfigError) as e:
        build_config(values)
    assert message in str(e.value)


def test_a_stage_the_curriculum_lacks_is_refused():
    with pytest.raises(ValueError, match=r"hgg_stages: stage 2 does not exist: reach_wall has stages 0-1"):
        Trainer(curriculum_task(REACH_WALL), TrainConfig(**FAST, hgg_stages=(0, 2)))


def test_old_configs_mean_every_stage():
    assert TrainConfig(method="hgg").hgg_stages is None
    assert build_config({"method": "hgg", "hgg_stages": [1, 0]}).hgg_stages == (0, 1)


def test_a_stage_shift_drops_the_goals_matched_for_the_old_stage():
    """The queue holds the rest of a cycle's goals, matched for stage 0's tasks: after the shift
    the next episode gets a goal matched anew (a fresh cycle), not one of those."""
    tr = Trainer(curriculum_task(REACH_WALL), TrainConfig(**FAST))
    try:
        tr.goals.options(1)  # a cycle of K = 4 goals matched, one taken
        assert len(tr.goals.queue) == 3
        tr._test_rollouts = lambda stage, n, *rest: EvalOutcome(1.0, n, n, n)  # stage 0 passed at this evaluation
        tr._evaluate_and_schedule()
        assert tr.state.stage == 1 and len(tr.goals.queue) == 0
        tr.goals.options(1)
        assert len(tr.goals.queue) == 3  # a new cycle
    finally:
        tr.close()


def test_coher_hgg_stages_is_the_hgg_method_through_the_stages_number_for_number():
    """What makes `--method coher --recipe fast` the earlier `--method hgg` with stage_shifts and
    hgg_stages [0]: the same plug-in, seeded the same way, on the same stages."""
    hgg = numbers(TrainConfig(**FAST, hgg_stages=(0,)))
    coher = numbers(TrainConfig(**{**FAST, "method": "coher", "stage_shifts": None}, coher_hgg_stages=(0,)))
    assert coher == hgg
    assert numbers(TrainConfig(**{**FAST, "method": "coher", "stage_shifts": None})) != hgg  # HGG's goals matter


def test_other_methods_ignore_coher_hgg_stages():
    for method in ("her", "cher"):
        tr = Trainer(curriculum_task(REACH_WALL), TrainConfig(**{**FAST, "method": method, "stage_shifts": None},
                                                              coher_hgg_stages=(0,)))
        try:
            assert tr.goals is None
        finally:
            tr.close()
