"""benchmarks/fork_run.py: a run forked at a checkpoint with changed settings."""

import importlib.util
import json
from pathlib import Path

import pytest
import yaml

from coher_kit.train.config import build_config
from coher_kit.train.envs import toy_task
from coher_kit.train.rundir import RunDir, RunIdentity
from coher_kit.train.trainer import Trainer

FAST = dict(hidden_sizes=(32, 32), batch_size=64, warmup_steps=100, batches_per_episode=4,
            buffer_episodes=200, torch_threads=1, num_envs=1)
SPEC = importlib.util.spec_from_file_location("fork_run", Path(__file__).resolve().parents[2] / "benchmarks" / "fork_run.py")
fork_run = importlib.util.module_from_spec(SPEC)
SPEC.loader.exec_module(fork_run)
SPEC = importlib.util.spec_from_file_location("compare_forks", Path(__file__).resolve().parents[2] / "benchmarks" / "compare_forks.py")
compare_forks = importlib.util.module_from_spec(SPEC)
SPEC.loader.exec_module(compare_forks)
IDENTITY = RunIdentity("toy-point", "0" * 64, "coher", 0)


def task():
    return toy_task(delta=0.0, eval_every=4, test_rollouts=2)  # shifts at 4, passed at 8


@pytest.fixture(scope="module")
def source(tmp_path_factory):
    root = tmp_path_factory.mktemp("src") / "run"
    cfg = build_config(dict(FAST, max_episodes=20, checkpoint_every_episodes=100))
    rd = RunDir.open(root, IDENTITY, resume=False)
    rd.write_setup(yaml.safe_dump(cfg.model_dump(mode="json"), sort_keys=False), [])
    tr = Trainer(task(), cfg, rd)
    try:
        tr.run()
    finally:
        tr.close()
    return root


def test_a_fork_starts_at_the_checkpoint_with_the_changed_settings_and_resumes(source, tmp_path):
    before = {p.name: p.read_bytes() for p in source.iterdir() if p.is_file()}
    ckpt = "ckpt_000000004"  # the shift to stage 1
    assert (source / "checkpoints" / ckpt).is_dir()
    dest = tmp_path / "fork"
    ev = fork_run.fork(source, dest, ckpt, {"current_stage_share": 0.5})
    assert ev["episodes"] == 4 and ev["changed"] == {"current_stage_share": [0.0, 0.5]}
    assert {p.name: p.read_bytes() for p in source.iterdir() if p.is_file()} == before  # the source is only read
    assert yaml.safe_load((dest / "config.yaml").read_text())["current_stage_share"] == 0.5
    assert [int(r["episodes"]) for r in RunDir.events_of(dest) if r["event"] == "shift"] == [4]
    assert [e["event"] for e in RunDir.events_of(dest)][-1] == "forked"
    assert (dest / "checkpoints" / "latest").read_text().strip() == ckpt
    cfg = build_config(yaml.safe_load((dest / "config.yaml").read_text()))
    tr = Trainer(task(), cfg, RunDir.open(dest, IDENTITY, resume=True))
    try:
        tr.resume()
        assert tr.state.episodes == 4 and tr.state.stage == 1 and tr.replay.current_share == 0.5
        assert tr.replay.stage[:4].tolist() == [0] * 4
        res = tr.run()
    finally:
        tr.close()
    assert res.solved and [s.episodes for s in res.shifts] == [4, 8]
    assert json.loads((dest / "summary.json").read_text())["result"] == "passed"
    for run in (dest, source):  # the fork and its control, from the fork's episode
        s = compare_forks.summarise(run, 4, window=4)
        assert (s["stage"], s["next_shift_at"], s["episodes_to_next_shift"], s["last_episodes"]) == (1, 8, 4, 8)
        assert s["windows"] == [{"episodes": [4, 8], "mean_success": s["last_success"], "evaluations": 1}]


@pytest.mark.parametrize(("changes", "message"), [
    ({"seed": 3}, "identity"), ({"no_such_key": 1}, "unknown key 'no_such_key'"),
    ({"current_stage_share": 2.0}, "current_stage_share")])
def test_a_fork_refuses_bad_changes_and_writes_nothing(source, tmp_path, changes, message):
    with pytest.raises(SystemExit, match=message):
        fork_run.fork(source, tmp_path / "fork", "ckpt_000000004", changes)
    assert not (tmp_path / "fork").exists()


def test_a_fork_names_the_checkpoints_it_has_when_asked_for_another(source, tmp_path):
    with pytest.raises(SystemExit, match="ckpt_000000004"):
        fork_run.fork(source, tmp_path / "fork", "ckpt_000000123", {"current_stage_share": 0.5})
