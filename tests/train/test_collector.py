"""The process collector: the same numbers as playing in this process, and clear failures."""

import contextlib
import os
from pathlib import Path

import numpy as np
import pytest

from coher_kit.train.collector import CollectorError, ProcessRollouts
from coher_kit.train.config import TrainConfig
from coher_kit.train.envs import curriculum_task, toy_task
from coher_kit.train.runtime.kernels import onednn_available
from coher_kit.train.trainer import Trainer

FAST = dict(hidden_sizes=(32, 32), batch_size=64, warmup_steps=100, batches_per_episode=4,
            buffer_episodes=200, torch_threads=1, max_episodes=16, seed=3)
REACH_WALL = Path(__file__).resolve().parents[2] / "curricula" / "reach_wall.yaml"


def numbers(task, cfg: TrainConfig) -> list[dict]:
    tr = Trainer(task, cfg)
    try:
        res = tr.run()
        rng_after = tr.act_rng.bit_generator.state
    finally:
        tr.close()
    assert len(res.metrics) >= 2 and res.metrics[-1]["updates"] > 0
    return [{k: v for k, v in m.items() if k not in ("wall_s", "episodes_per_s")} for m in res.metrics] + [rng_after]


@pytest.mark.parametrize("num_envs, overlap, kernel", [(1, True, "blas"), (2, True, "blas"), (1, False, "blas"),
                                                      (1, True, "onednn")])
def test_the_process_collector_gives_the_numbers_of_the_thread_collector(num_envs, overlap, kernel):
    if kernel == "onednn" and not onednn_available():
        pytest.skip("this torch build has no oneDNN")
    task = toy_task(eval_every=4, test_rollouts=4)
    # onednn: the worker's actor acts with the learner's kernels, so the episodes are the same too
    cfg = TrainConfig(**FAST, num_envs=num_envs, overlap_updates=overlap, cpu_linear=kernel)
    here = numbers(task, cfg)
    there = numbers(task, cfg.model_copy(update={"collector": "process"}))
    assert there == here
    other_seed = numbers(task, cfg.model_copy(update={"collector": "process", "seed": 4}))
    assert other_seed != here


def test_hgg_runs_are_deterministic_and_the_same_with_either_collector():
    # HGG asks the env copies for tasks (`call`) and resets them with its goals (reset options);
    # its first tasks are sampled before any training episode, from seeded copies
    task = curriculum_task(REACH_WALL)
    cfg = TrainConfig(**{**FAST, "max_episodes": 8, "warmup_steps": 50}, method="hgg", num_envs=1,
                      eval_every_episodes=4, test_rollouts=2, hgg_goals_per_cycle=4, hgg_pool_size=20,
                      overlap_updates=True)
    assert numbers(task, cfg.model_copy(update={"collector": "process"})) == numbers(task, cfg)


def test_a_failure_in_the_worker_is_raised_here_with_its_traceback():
    roll = ProcessRollouts(toy_task().make_env, 1, 25)
    try:
        with pytest.raises(CollectorError, match=r"the collector process failed:(.|\n)*stage 7"):
            roll.set_stage(7)
        roll.set_stage(1)  # still serving after an error
        assert roll.vec.single_action_space.shape == (2,)
        assert list(roll.vec.call("accepts_task_options")) == [False]
    finally:
        roll.close()


def test_a_dead_worker_gives_a_clear_error_and_close_does_not_hang():
    roll = ProcessRollouts(toy_task().make_env, 1, 25)
    roll._proc.kill()
    roll._proc.join()
    with pytest.raises(CollectorError, match=r"the collector process died \(exit code -9\)"):
        roll.seed(0)
    roll.close()


def test_closing_with_an_episode_in_flight_collects_it_first():
    cfg = TrainConfig(**FAST, num_envs=1, collector="process")
    tr = Trainer(toy_task(), cfg)
    try:
        tr.rollouts.submit(tr._policy(explore=True, random_only=True))
        with pytest.raises(RuntimeError, match="still playing an episode"):
            tr.rollouts.seed(1)
    finally:
        tr.close()
    assert not tr.rollouts._proc.is_alive() and tr.rollouts._proc.exitcode == 0
    ep_rng = np.random.default_rng([3, 1]).bit_generator.state
    assert tr.act_rng.bit_generator.state == ep_rng  # an episode never collected does not move it


def test_a_run_may_resume_with_the_other_collector_and_gets_the_same_numbers(tmp_path):
    import shutil

    from coher_kit.train.api import prepare_training

    first = tmp_path / "thread"
    settings = tmp_path / "settings.yaml"
    settings.write_text("hidden_sizes: [16, 16]\nbatch_size: 32\nwarmup_steps: 100\nbatches_per_episode: 2\n"
                        "eval_every_episodes: 2\ntest_rollouts: 2\nnum_envs: 1\noverlap_updates: true\n"
                        "torch_threads: 1\ncheckpoint_every_episodes: 2\n")
    tr = prepare_training(REACH_WALL, run_dir=first, config=settings, max_episodes=4)
    try:
        tr.run()
    finally:
        tr.close()
    second = tmp_path / "process"
    shutil.copytree(first, second)
    (tmp_path / "process.yaml").write_text(settings.read_text() + "collector: process\n")
    rows = {}
    for root, cfg in ((first, settings), (second, tmp_path / "process.yaml")):
        tr = prepare_training(REACH_WALL, run_dir=root, config=cfg, resume=True, max_episodes=8)
        try:
            assert tr.cfg.collector == ("process" if root == second else "thread")
            rows[root] = [{k: v for k, v in m.items() if k not in ("wall_s", "episodes_per_s")} for m in tr.run().metrics]
        finally:
            tr.close()
    assert [r["episodes"] for r in rows[first]] == [2, 4, 6, 8]
    assert rows[second] == rows[first]
    # every resume is on record, with what it changed and the versions it ran with
    from coher_kit.sweep.runs import read_run
    from coher_kit.train.rundir import RunDir

    budget = {"max_episodes": [4, 8]}
    for root, changed in ((first, budget), (second, {**budget, "collector": ["thread", "process"]})):
        (ev,) = [e for e in RunDir.events_of(root) if e["event"] == "resumed"]
        assert ev["episodes"] == 4 and ev["changed"] == changed and "git_revision" in ev["versions"]
        assert "torch" in ev["versions"] and ev["machine"]["logical_cpus"] == os.cpu_count()
        assert read_run(root).config["collector"] == ("process" if root == second else "thread")
    assert "collector: thread" in (second / "config.yaml").read_text()  # as the run was started


def test_busy_says_whether_the_episode_in_flight_is_still_being_played():
    import os
    import signal
    import time

    tr = Trainer(toy_task(), TrainConfig(**FAST, num_envs=1, collector="process"))
    try:
        assert not tr.rollouts.busy()  # nothing in flight
        # Hold the worker so that it cannot answer before we ask: a short episode on a fast
        # machine is otherwise played before `busy()` is called (CI saw exactly that race).
        pid = tr.rollouts._proc.pid
        os.kill(pid, signal.SIGSTOP)
        try:
            tr.rollouts.submit(tr._policy(explore=True, random_only=True))
            time.sleep(0.05)
            assert tr.rollouts.busy()  # submitted, not yet played
        finally:
            os.kill(pid, signal.SIGCONT)
        t0 = time.time()
        while tr.rollouts.busy():
            assert time.time() - t0 < 60, "the episode never finished"
            time.sleep(0.001)
        ep = tr.rollouts.result()  # it has arrived: returns at once
        assert ep["obs"].shape[0] == 1 and not tr.rollouts.busy()
    finally:
        tr.close()


@pytest.mark.parametrize("make_task", [lambda: toy_task(), lambda: curriculum_task(REACH_WALL)], ids=["toy", "reach_wall"])
def test_local_copies_step_like_gymnasiums_sync_vector_env(make_task):
    """Rollouts' in-process copies (LocalCopies) give SyncVectorEnv's observations, rewards, flags
    and is_success, with the same dtypes, and set/get attributes on every copy the same way."""
    import copy
    import functools

    import gymnasium as gym

    from coher_kit.train.envs import LocalCopies, _with_task_options

    task = make_task()
    fns = [functools.partial(_with_task_options, task.make_env)] * 2
    ours, ref = LocalCopies(fns), gym.vector.SyncVectorEnv(fns)
    try:
        assert ours.single_observation_space == ref.single_observation_space
        assert ours.single_action_space == ref.single_action_space
        rng = np.random.default_rng(0)

        def same(a, b):
            assert a.keys() == b.keys()
            for k in a:
                assert a[k].dtype == b[k].dtype and np.array_equal(a[k], b[k]), k

        for episode, seed in enumerate([5, None]):
            same(ours.reset(seed=seed)[0], ref.reset(seed=seed)[0])
            for t in range(task.episode_steps):
                a = rng.uniform(-1, 1, (2, *ours.single_action_space.shape)).astype(np.float32)
                o1, r1, te1, tr1, i1 = ours.step(a)
                o2, r2, te2, tr2, i2 = ref.step(a)
                same(o1, o2)
                for x, y in ((r1, r2), (te1, te2), (tr1, tr2), (i1["is_success"], i2["is_success"])):
                    assert x.dtype == y.dtype and np.array_equal(x, y)
            assert tr1.all()  # the episode's last step
            # the streams already match; copies of ref's generators keep them so through set_attr
            ours.set_attr("np_random", [copy.deepcopy(g) for g in ref.get_attr("np_random")])
        ours.set_attr("pending_options", [{"goal": 1}, None])
        assert ours.get_attr("pending_options") == ({"goal": 1}, None)
        assert ours.call("accepts_task_options") == ref.call("accepts_task_options")
        with pytest.raises(ValueError, match="3 values of 'pending_options' for 2 env copies"):
            ours.set_attr("pending_options", [None] * 3)
    finally:
        ours.close()
        ref.close()


def _explore_actions(color: float, copies: int = 64, steps: int = 100, seed: int = 0) -> np.ndarray:
    """The exploration actions [copies, steps, a] of one episode of a policy whose own action is 0."""
    from coher_kit.train.collector import EpisodeActing
    from coher_kit.train.ddpg import PolicySnapshot

    cfg = TrainConfig(noise_color=color, noise_std=0.2, random_eps=0.0, hidden_sizes=(8,))
    snap = PolicySnapshot.blank(3, 2, cfg)
    for p in snap.actor.parameters():
        p.data.zero_()  # tanh(0): the policy's action is 0, so the actions are the noise
    play = EpisodeActing(snap, np.random.default_rng(seed), explore=True, random_only=False, episode_steps=steps)
    obs = {"observation": np.zeros((copies, 2)), "desired_goal": np.zeros((copies, 1))}
    acts = np.stack([play(obs) for _ in range(steps)], 1)
    with pytest.raises(RuntimeError, match="100 steps") if color > 0 else contextlib.nullcontext():
        play(obs)
    return acts


def test_pink_noise_drifts_over_the_episode_with_the_same_spread_per_step():
    white, pink = _explore_actions(0.0), _explore_actions(1.0)
    for acts in (white, pink):
        assert np.std(acts) == pytest.approx(0.2, rel=0.15)  # noise_std per step, whatever the colour

    def lag1(acts):
        x = acts - acts.mean(1, keepdims=True)
        return float(np.sum(x[:, 1:] * x[:, :-1]) / np.sum(x * x))

    assert abs(lag1(white)) < 0.05
    assert lag1(pink) > 0.4
    # the gripper's commanded displacement over the episode: a sum of correlated steps spreads wider
    assert np.std(pink.sum(1)) > 2.5 * np.std(white.sum(1))
    assert not np.array_equal(_explore_actions(1.0, seed=1), pink)
    np.testing.assert_array_equal(_explore_actions(1.0), pink)


@pytest.mark.parametrize("num_envs", [1, 2])
def test_coloured_noise_gives_the_same_numbers_with_either_collector_and_not_those_of_white(num_envs):
    task = toy_task(eval_every=4, test_rollouts=4)
    cfg = TrainConfig(**FAST, num_envs=num_envs, overlap_updates=True, noise_color=1.0)
    here = numbers(task, cfg)
    assert numbers(task, cfg.model_copy(update={"collector": "process"})) == here
    assert numbers(task, cfg.model_copy(update={"noise_color": 0.0})) != here
