"""The training loop on the 2-D toy task: determinism, checkpoints, divergence."""

import os
import signal
import time

import numpy as np
import pytest
import torch

from coher_kit.train.config import TrainConfig
from coher_kit.train.envs import toy_task
from coher_kit.train.runtime.kernels import onednn_available
from coher_kit.train.rundir import RunDir, RunIdentity
from coher_kit.train.trainer import Trainer, TrainingError

FAST = dict(hidden_sizes=(32, 32), batch_size=64, warmup_steps=100, batches_per_episode=4,
            buffer_episodes=200, torch_threads=1)


def run(cfg: TrainConfig, run_dir=None) -> tuple[Trainer, object]:
    tr = Trainer(toy_task(eval_every=4, test_rollouts=4), cfg, run_dir)
    try:
        return tr, tr.run()
    finally:
        tr.close()


def numbers(metrics):
    return [{k: v for k, v in m.items() if k not in ("wall_s", "episodes_per_s")} for m in metrics]


@pytest.mark.parametrize("num_envs, overlap", [(1, False), (2, False), (1, True), (2, True)])
def test_same_seed_gives_the_same_metrics(num_envs, overlap):
    cfg = TrainConfig(**FAST, num_envs=num_envs, overlap_updates=overlap, max_episodes=16, seed=3)
    a, b = run(cfg)[1], run(cfg)[1]
    assert len(a.metrics) == 4
    assert numbers(a.metrics) == numbers(b.metrics)
    c = run(cfg.model_copy(update={"seed": 4}))[1]
    assert numbers(c.metrics) != numbers(a.metrics)


def test_onednn_kernels_give_a_run_of_their_own_the_same_every_time():
    if not onednn_available():
        pytest.skip("this torch build has no oneDNN")
    cfg = TrainConfig(**FAST, num_envs=1, overlap_updates=True, max_episodes=16, seed=3, cpu_linear="onednn")
    a, b = run(cfg)[1], run(cfg)[1]
    assert len(a.metrics) == 4 and numbers(a.metrics) == numbers(b.metrics)
    blas = run(cfg.model_copy(update={"cpu_linear": "blas"}))[1]
    # other last bits in every product: the same run up to rounding, until the episodes part
    assert numbers(blas.metrics) != numbers(a.metrics)
    assert [m["episodes"] for m in blas.metrics] == [m["episodes"] for m in a.metrics]
    assert blas.metrics[0]["critic_loss"] == pytest.approx(a.metrics[0]["critic_loss"], rel=1e-3)


def test_batched_test_envs_are_deterministic_and_play_different_tasks():
    cfg = TrainConfig(**FAST, num_envs=1, test_envs=3, max_episodes=12, seed=5)
    a, b = run(cfg)[1], run(cfg)[1]
    assert numbers(a.metrics) == numbers(b.metrics) and len(a.metrics) == 3
    tr = Trainer(toy_task(eval_every=4, test_rollouts=4), cfg)
    try:
        tr._test.seed(0)
        ep = tr._test.run(tr._policy(explore=False))
        goals = ep["g"][:, 0]
        assert goals.shape[0] == 3 and len({tuple(g) for g in goals.round(6)}) == 3  # seed + i per copy
        rounds, play = iter([[1.0, 0.0, 1.0], [1.0, 1.0, 1.0]]), tr._test.run

        def scripted(policy):  # the real rollouts, with known successes
            return dict(play(policy), success=np.array(next(rounds)))

        tr._test.run = scripted
        assert tr.evaluate(episodes=4) == 0.75  # the first 4 of 2 x 3 played: 1, 0, 1, 1
    finally:
        tr.close()


def test_budget_counts_episodes_and_env_steps():
    tr, res = run(TrainConfig(**FAST, num_envs=2, max_episodes=10))
    assert res.state.finished and res.state.reason == "budget" and res.state.episodes == 10
    assert res.env_steps == 10 * 25 and tr.replay.episodes_added == 10
    # evaluations at 4 and 8, and a last one at the budget
    assert [m["episodes"] for m in res.metrics] == [4, 8, 10]
    assert tr.agent.updates == (10 - 3) * 4  # training starts with the 4th episode (100 warm-up steps)


def test_overlapped_updates_do_the_same_amount_of_work():
    tr, res = run(TrainConfig(**FAST, num_envs=2, overlap_updates=True, max_episodes=10))
    assert tr.agent.updates == (10 - 3) * 4 and not tr._pending
    plain = run(TrainConfig(**FAST, num_envs=2, max_episodes=10))[1]
    # same work, different order: the first evaluations (before any overlap) agree
    assert numbers(res.metrics)[0] == numbers(plain.metrics)[0]


def identity():
    return RunIdentity("toy-point", "0" * 64, "coher", 0)


def test_checkpoint_round_trip_restores_everything(tmp_path):
    cfg = TrainConfig(**FAST, num_envs=1, max_episodes=12, checkpoint_every_episodes=100)
    rd = RunDir.open(tmp_path / "run", identity(), resume=False)
    tr, res = run(cfg, rd)
    state, replay, path = rd.load_checkpoint()
    assert path.name == "ckpt_000000012"
    other = Trainer(toy_task(eval_every=4, test_rollouts=4), cfg, None)
    try:
        other.load_state_dict(state, replay)
        assert other.state == tr.state and other.env_steps == tr.env_steps
        assert other.replay.size == tr.replay.size == 12
        assert np.array_equal(other.replay.obs[:12], tr.replay.obs[:12])
        for a, b in zip(tr.agent.critic.parameters(), other.agent.critic.parameters()):
            assert torch.equal(a, b)
        assert np.array_equal(other.agent.normalizer.mean, tr.agent.normalizer.mean)
        # the next sampled batch and update are identical: rng, optimiser and targets restored
        tr.rng.bit_generator.state = state["rng"]
        ba, bb = tr.replay.sample(64, tr.rng), other.replay.sample(64, other.rng)
        assert all(np.array_equal(x, y) for x, y in zip(ba, bb))
        assert tr.agent.update(ba) == other.agent.update(bb)
    finally:
        other.close()
    # the resume point written at the start and the final checkpoint (keep_checkpoints = 2)
    assert sorted(p.name for p in (tmp_path / "run" / "checkpoints").glob("ckpt_*")) == [
        "ckpt_000000000", "ckpt_000000012"]


def test_episodes_are_tagged_with_their_stage_and_old_checkpoints_get_the_tags_back(tmp_path):
    # delta 0: every evaluation promotes, so 4 episodes on stage 0, 4 on stage 1, passed at 8
    task = toy_task(delta=0.0, eval_every=4, test_rollouts=2)
    cfg = TrainConfig(**FAST, num_envs=1, max_episodes=20, current_stage_share=0.5, checkpoint_every_episodes=100)
    rd = RunDir.open(tmp_path / "run", identity(), resume=False)
    tr = Trainer(task, cfg, rd)
    try:
        res = tr.run()
    finally:
        tr.close()
    assert [(s.episodes, s.to_stage) for s in res.shifts] == [(4, 1), (8, None)]
    assert tr.replay.stage[:8].tolist() == [0] * 4 + [1] * 4 and tr.replay.current_stage == 1
    state, replay, _ = rd.load_checkpoint()
    assert replay["stage"].tolist() == [0] * 4 + [1] * 4
    del replay["stage"]  # a checkpoint of an earlier version: the tags come back from the shifts
    other = Trainer(task, cfg, None)
    try:
        other.load_state_dict(state, replay)
        assert other.replay.stage[:8].tolist() == [0] * 4 + [1] * 4 and other.replay.current_stage == 1
    finally:
        other.close()


def test_nan_losses_stop_with_a_message_and_keep_the_last_good_checkpoint(tmp_path, monkeypatch):
    cfg = TrainConfig(**FAST, num_envs=1, max_episodes=40, checkpoint_every_episodes=8)
    rd = RunDir.open(tmp_path / "run", identity(), resume=False)
    tr = Trainer(toy_task(eval_every=4, test_rollouts=4), cfg, rd)
    calls = {"n": 0}
    real = tr.replay.reward_fn

    def poisoned(a, d, info):
        calls["n"] += 1
        r = real(a, d, info)
        return r * np.nan if tr.state.episodes >= 18 else r

    tr.replay.reward_fn = poisoned
    try:
        with pytest.raises(TrainingError, match=r"critic_loss is not finite at update \d+ \(episode 18\); "
                                                r"the last good checkpoint is .*ckpt_000000016"):
            tr.run()
    finally:
        tr.close()
    state, _, path = rd.load_checkpoint()
    assert path.name == "ckpt_000000016" and state["scheduler"]["episodes"] == 16
    assert all(torch.isfinite(v).all() for v in state["agent"]["critic"].values())


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
def test_the_same_code_trains_on_cuda(tmp_path):
    rd = RunDir.open(tmp_path / "run", identity(), resume=False)
    tr, res = run(TrainConfig(**FAST, num_envs=2, max_episodes=8, device="cuda"), rd)
    assert next(tr.agent.critic.parameters()).is_cuda
    assert res.state.episodes == 8 and tr.agent.updates == (8 - 3) * 4
    assert all(np.isfinite(m["critic_loss"]) for m in res.metrics[1:])
    # what a GPU run writes loads on a machine without one: every tensor is saved on the CPU
    for f in (tmp_path / "run" / "policy_final.pt", *(tmp_path / "run" / "checkpoints").glob("*/state.pt")):
        state = torch.load(f, weights_only=False)
        tensors = [t for part in state.values() if isinstance(part, dict) for t in _tensors(part)]
        assert tensors and all(t.device.type == "cpu" for t in tensors), f
    # and resumes on the GPU: parameters and Adam state go back to it
    tr2 = Trainer(toy_task(eval_every=4, test_rollouts=4), TrainConfig(**FAST, num_envs=2, max_episodes=10, device="cuda"),
                  RunDir.open(tmp_path / "run", identity(), resume=True))
    try:
        tr2.resume()
        assert all(s["exp_avg"].is_cuda for s in tr2.agent.critic_opt.state.values())
        assert tr2.run().state.episodes == 10
    finally:
        tr2.close()


def _tensors(obj):
    if isinstance(obj, torch.Tensor):
        yield obj
    elif isinstance(obj, dict):
        for v in obj.values():
            yield from _tensors(v)
    elif isinstance(obj, (list, tuple)):
        for v in obj:
            yield from _tensors(v)


def test_gymnasium_robotics_fetch_reach_runs_through_the_same_trainer():
    from coher_kit.train.envs import fetch_reach_task

    tr = Trainer(fetch_reach_task(), TrainConfig(**FAST, num_envs=2, max_episodes=4, eval_every_episodes=2,
                                                 test_rollouts=2))
    try:
        res = tr.run()
    finally:
        tr.close()
    assert res.env_steps == 4 * 50 and tr.replay.obs.shape[1:] == (51, 10)
    assert tr.agent.updates == (4 - 1) * 4  # warm-up of 100 steps = 2 episodes of 50


def test_toy_wall_blocks_the_straight_path():
    from coher_kit.train.toy import PointGoalEnv

    env = PointGoalEnv()
    env.reset(seed=0)
    env._pos[:] = (-0.05, 0.0)
    env.step(np.array([1.0, 0.0]))
    assert env._pos[0] > 0  # stage 0: open
    env.set_stage(1)
    env.reset(seed=0)
    env._pos[:] = (-0.05, 0.0)
    env.step(np.array([1.0, 0.0]))
    assert env._pos[0] == -0.05  # the wall stops it
    env._pos[:] = (-0.05, 0.5)
    env.step(np.array([1.0, 0.0]))
    assert env._pos[0] > 0  # around the wall's end


@pytest.mark.parametrize(("keep_shifts", "left"), [(True, ["ckpt_000000004", "ckpt_000000008"]), (False, ["ckpt_000000008"])])
def test_the_checkpoints_of_the_shifts_are_kept(tmp_path, keep_shifts, left):
    # delta 0: shifts at 4 and 8 (passed); checkpoints at 0, 4, 8; keep_checkpoints 1 keeps the newest
    cfg = TrainConfig(**FAST, num_envs=1, max_episodes=20, keep_checkpoints=1, keep_shift_checkpoints=keep_shifts,
                      checkpoint_every_episodes=100)
    tr = Trainer(toy_task(delta=0.0, eval_every=4, test_rollouts=2), cfg, RunDir.open(tmp_path / "run", identity(), resume=False))
    try:
        tr.run()
    finally:
        tr.close()
    assert sorted(p.name for p in (tmp_path / "run" / "checkpoints").glob("ckpt_*")) == left


def test_the_current_stage_share_changes_nothing_before_the_first_shift():
    # every episode is on the current stage: the same draws, so a fork at the first shift is the arm
    a = run(TrainConfig(**FAST, num_envs=1, max_episodes=12))[1]
    b = run(TrainConfig(**FAST, num_envs=1, max_episodes=12, current_stage_share=0.5))[1]
    assert not a.shifts and numbers(a.metrics) == numbers(b.metrics)


def _stop_at(episodes: int, deliveries: int = 1):
    """A reporter that sends this process the Ctrl-C of a user once `episodes` are played
    (`deliveries` times in a row, each handled before the next is sent)."""

    def report(msg: dict) -> None:
        if msg["kind"] == "round" and msg["episodes"] == episodes:
            for _ in range(deliveries):
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.01)  # the handler runs here; two pending SIGINTs would merge into one

    return report


@pytest.mark.parametrize("extra", [dict(num_envs=1), dict(num_envs=2, overlap_updates=True, test_envs=3),
                                   dict(num_envs=1, overlap_updates=True, collector="process", n_step=3),
                                   dict(num_envs=2, noise_color=1.0),
                                   dict(num_envs=1, overlap_updates=True, collector="process", cpu_linear="onednn")],
                         ids=["plain", "overlap-test-envs", "process-collector", "pink-noise", "onednn"])
def test_a_run_stopped_and_resumed_gives_the_numbers_of_the_run_that_never_stopped(tmp_path, extra):
    # stopped between two evaluations (every 4): the reset streams of the training and test envs,
    # the owed batches and the loss sums since the last evaluation all come back from the checkpoint
    if extra.get("cpu_linear") == "onednn" and not onednn_available():
        pytest.skip("this torch build has no oneDNN")
    cfg = TrainConfig(**FAST, **extra, max_episodes=24, seed=2, checkpoint_every_episodes=100)
    task = toy_task(eval_every=4, test_rollouts=4)
    whole = run(cfg, RunDir.open(tmp_path / "whole", identity(), resume=False))[1]
    tr = Trainer(task, cfg, RunDir.open(tmp_path / "cut", identity(), resume=False), _stop_at(10))
    try:
        first = tr.run()
    finally:
        tr.close()
    assert first.interrupted and first.state.episodes == 10 and len(first.metrics) == 2
    tr = Trainer(task, cfg, RunDir.open(tmp_path / "cut", identity(), resume=True))
    try:
        tr.resume()
        assert tr.state.episodes == 10
        rest = tr.run()
    finally:
        tr.close()
    assert not rest.interrupted and len(whole.metrics) == 6
    assert numbers(rest.metrics) == numbers(whole.metrics)
    assert tr.agent.updates == (24 - 3) * cfg.batches_per_episode  # training starts with the 4th episode


@pytest.mark.parametrize("collector", ["thread", "process"])
def test_a_resume_with_other_env_copies_reseeds_them(tmp_path, collector):
    # the saved reset streams are of one copy; two copies start from fresh seeds instead: the
    # seeds a run with two copies draws at episode 6 (seed + 7919 x 6), unlike a resume with one
    import shutil

    cfg = TrainConfig(**FAST, num_envs=1, collector=collector, max_episodes=6, checkpoint_every_episodes=100)
    run(cfg, RunDir.open(tmp_path / "run", identity(), resume=False))
    shutil.copytree(tmp_path / "run", tmp_path / "same")

    def goals_after_resume(root, num_envs):
        """The desired goals of episodes 6 and 7 (the first round after the resume) and the stage."""
        tr = Trainer(toy_task(eval_every=4, test_rollouts=4),
                     cfg.model_copy(update={"num_envs": num_envs, "max_episodes": 10}),
                     RunDir.open(root, identity(), resume=True))
        try:
            tr.resume()
            stage = tr.state.stage
            res = tr.run()
            return tr.replay.g[6:8, 0].copy(), stage, res
        finally:
            tr.close()

    two, stage, res = goals_after_resume(tmp_path / "run", 2)
    assert res.state.episodes == 10 and not res.interrupted
    one = goals_after_resume(tmp_path / "same", 1)[0]
    fresh = Trainer(toy_task(eval_every=4, test_rollouts=4), cfg.model_copy(update={"num_envs": 2}))
    try:
        fresh.rollouts.seed(cfg.seed + 7919 * 6)
        fresh.rollouts.set_stage(stage)
        expected = fresh.rollouts.run(fresh._policy(explore=True))["g"][:, 0]
    finally:
        fresh.close()
    assert np.array_equal(two, expected)
    assert not np.array_equal(two[:1], one[:1])  # the one-copy resume goes on with its saved stream


def test_a_checkpoint_of_an_older_version_still_resumes(tmp_path):
    # written before the reset streams, owed batches and loss sums were saved: fresh env seeds
    cfg = TrainConfig(**FAST, num_envs=1, max_episodes=10, checkpoint_every_episodes=100)
    rd = RunDir.open(tmp_path / "run", identity(), resume=False)
    run(cfg, rd)
    state, replay, _ = rd.load_checkpoint()
    for key in ("envs", "losses", "pending"):
        del state[key]
    tr = Trainer(toy_task(eval_every=4, test_rollouts=4), cfg.model_copy(update={"max_episodes": 14}), None)
    try:
        tr.load_state_dict(state, replay)
        res = tr.run()
    finally:
        tr.close()
    # 10: the budget's evaluation before the resume; 12 on the cadence of 4 as in a run started with 14
    assert res.state.episodes == 14 and [m["episodes"] for m in res.metrics] == [4, 8, 10, 12, 14]


def test_the_checkpoint_cadence_does_not_change_the_numbers(tmp_path):
    # with overlapped updates a checkpoint used to run the owed batches before their round
    cfg = TrainConfig(**FAST, num_envs=1, overlap_updates=True, max_episodes=16, seed=1)
    plain = run(cfg)[1]
    often = run(cfg.model_copy(update={"checkpoint_every_episodes": 3}), RunDir.open(tmp_path / "run", identity(), resume=False))[1]
    assert numbers(often.metrics) == numbers(plain.metrics)


def test_cpu_facts_reads_the_model_and_the_matmul_instruction_sets():
    from coher_kit.train.rundir import cpu_facts

    text = ("processor\t: 0\nmodel name\t: Intel(R) Xeon(R) Processor @ 2.00GHz\n"
            "flags\t\t: fpu sse avx2 avx512f avx512_bf16 amx_tile amx_bf16 avx512_vnni\n\n"
            "processor\t: 1\nmodel name\t: Other\nflags\t\t: fpu\n")
    assert cpu_facts(text) == {"cpu_model": "Intel(R) Xeon(R) Processor @ 2.00GHz",
                               "cpu_flags": ["avx2", "avx512f", "avx512_vnni", "avx512_bf16", "amx_tile", "amx_bf16"]}
    # a host without AVX-512 and AMX (no bf16 products there), and a /proc/cpuinfo without the fields
    assert cpu_facts("model name : AMD EPYC\nflags : sse avx avx2\n")["cpu_flags"] == ["avx2"]
    assert cpu_facts("processor : 0\n") == {"cpu_model": None, "cpu_flags": []}


def test_a_second_sigint_aborts_only_when_it_is_a_second_ctrl_c():
    from coher_kit.train.trainer import _StopFlag

    now = [100.0]
    flag = _StopFlag(grace_s=1.0, clock=lambda: now[0])
    flag._handle(signal.SIGINT, None)
    assert flag.requested
    now[0] += 0.01  # the same request again (forwarded by a sweep, or pkill -f matched this run too)
    flag._handle(signal.SIGINT, None)
    now[0] += 1.0  # a person pressed Ctrl-C again
    with pytest.raises(KeyboardInterrupt):
        flag._handle(signal.SIGINT, None)


def test_one_sigint_delivered_twice_still_saves_a_checkpoint(tmp_path):
    # a sweep forwards Ctrl-C to its runs, and `pkill -INT -f` can match a run as well as its sweep:
    # the run sees two SIGINTs milliseconds apart, which must not count as "abort without saving"
    cfg = TrainConfig(**FAST, num_envs=1, max_episodes=24, checkpoint_every_episodes=100)
    tr = Trainer(toy_task(eval_every=4, test_rollouts=4), cfg, RunDir.open(tmp_path / "run", identity(), resume=False),
                 _stop_at(10, deliveries=2))
    try:
        res = tr.run()
    finally:
        tr.close()
    assert res.interrupted and res.state.episodes == 10
    assert (tmp_path / "run" / "checkpoints" / "latest").read_text().strip() == "ckpt_000000010"
