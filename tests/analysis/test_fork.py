"""`coher-kit fork`: a run forked at a checkpoint with changed settings, resumed from there."""

import json

import pytest
import yaml

from coher_kit.analysis import AnalysisError
from coher_kit.analysis.fork import fork, parse_sets
from coher_kit.train.config import build_config
from coher_kit.train.envs import toy_task
from coher_kit.train.rundir import RunDir, RunIdentity
from coher_kit.train.trainer import Trainer
from tests.analysis.cli import run

FAST = dict(hidden_sizes=(32, 32), batch_size=64, warmup_steps=100, batches_per_episode=4,
            buffer_episodes=200, torch_threads=1, num_envs=1)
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


def test_a_fork_starts_at_the_checkpoint_with_the_changed_settings_and_resumes(source, tmp_path, capsys):
    before = {p.name: p.read_bytes() for p in source.iterdir() if p.is_file()}
    ckpt = "ckpt_000000004"  # the shift to stage 1
    assert (source / "checkpoints" / ckpt).is_dir()
    dest = tmp_path / "fork"
    code, out, err = run(capsys, "fork", source, dest, "--checkpoint", ckpt, "--set", "current_stage_share=0.5")
    assert (code, err) == (0, "")
    assert out.startswith(f"{dest} starts at episode 4 of {source} with current_stage_share 0.0 -> 0.5;")
    ev = RunDir.events_of(dest)[-1]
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
    # the fork and its control (the source's own continuation) from the fork's episode on
    fork_rows = [r for r in RunDir(dest, None).read_metrics() if int(r["episodes"]) > 4]
    control_rows = [r for r in RunDir(source, None).read_metrics() if int(r["episodes"]) > 4]
    assert [int(r["episodes"]) for r in fork_rows] == [int(r["episodes"]) for r in control_rows] == [8]


@pytest.mark.parametrize(("changes", "message"), [
    ({"seed": 3}, "identity"), ({"no_such_key": 1}, "unknown key 'no_such_key'"),
    ({"current_stage_share": 2.0}, "current_stage_share")])
def test_a_fork_refuses_bad_changes_and_writes_nothing(source, tmp_path, changes, message):
    with pytest.raises(AnalysisError, match=message) as exc:
        fork(source, tmp_path / "fork", "ckpt_000000004", changes)
    assert exc.value.exit_code == 2
    assert not (tmp_path / "fork").exists() and not (tmp_path / ".fork.tmp").exists()


def test_a_fork_names_the_checkpoints_it_has_when_asked_for_another(source, tmp_path, capsys):
    code, out, err = run(capsys, "fork", source, tmp_path / "fork", "--checkpoint", "ckpt_000000123",
                         "--set", "current_stage_share=0.5")
    assert code == 1 and out == ""
    assert err == (f"error: coher-kit fork: {source / 'checkpoints' / 'ckpt_000000123'}: no such checkpoint "
                   "(the run has: ckpt_000000004, ckpt_000000008)\n")
    assert not (tmp_path / "fork").exists()


@pytest.mark.parametrize(("sets", "message"), [
    (["share"], "--set 'share': expected KEY=VALUE"), (["=1"], "--set '=1': expected KEY=VALUE"),
    ([], "nothing to change: give at least one --set KEY=VALUE")])
def test_set_values_are_key_equals_yaml(sets, message):
    with pytest.raises(AnalysisError, match=message) as exc:
        parse_sets(sets)
    assert exc.value.exit_code == 2
    assert parse_sets(["n_step=3", "hgg_stages=[0]", "noise_color=1.0"]) == {
        "n_step": 3, "hgg_stages": [0], "noise_color": 1.0}


def test_a_fork_into_a_directory_that_holds_files_is_refused(source, tmp_path, capsys):
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "keep.txt").write_text("x")
    code, _, err = run(capsys, "fork", source, tmp_path / "busy", "--checkpoint", "ckpt_000000004",
                       "--set", "n_step=2")
    assert code == 1 and "exists and is not an empty directory" in err and err.count("\n") == 1
    assert sorted(p.name for p in (tmp_path / "busy").iterdir()) == ["keep.txt"]
