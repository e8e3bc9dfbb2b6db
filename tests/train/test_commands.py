"""`coher-kit train` / `coher-kit evaluate` on the shipped demo curriculum, with a tiny learner."""

import hashlib
import json
import os
import platform
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from coher_kit.cli import app
from coher_kit.train.api import prepare_training

ROOT = Path(__file__).resolve().parents[2]
CURRICULUM = ROOT / "curricula" / "reach_wall.yaml"
FIXTURES = Path(__file__).parent / "fixtures"
TINY = FIXTURES / "tiny.yaml"


def train(*args):
    result = CliRunner().invoke(app, ["train", str(CURRICULUM), "--config", str(TINY), "--no-progress", *map(str, args)])
    return result


def one_line_error(result, contains, code: int = 1):
    assert result.exit_code == code and isinstance(result.exception, SystemExit), (result.output, result.exception)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and contains in lines[0], result.stderr
    assert "Traceback" not in result.output


def test_train_writes_a_complete_run_directory(tmp_path):
    run = tmp_path / "run"
    r = train("--run-dir", run, "--max-episodes", 6, "--seed", 2)
    assert r.exit_code == 0, r.output
    assert "stopped at the budget on stage 0 'open' after 6 episodes" in r.stdout
    for name in ("run.json", "config.yaml", "curriculum.yaml", "stages.json", "versions.json", "metrics.csv", "events.jsonl",
                 "summary.json", "policy_final.pt", "policy_best.pt", "checkpoints/latest"):
        assert (run / name).exists(), name
    assert list((run / "tb").glob("events.out.tfevents.*"))
    rows = (run / "metrics.csv").read_text().splitlines()
    assert rows[0].startswith("episodes,env_steps,stage,stage_name,success,critic_loss")
    assert [int(x.split(",")[0]) for x in rows[1:]] == [2, 4, 6]
    assert json.loads((run / "summary.json").read_text())["result"] == "budget"
    assert (run / "curriculum.yaml").read_text() == CURRICULUM.read_text()
    resolved = json.loads((run / "curriculum.resolved.json").read_text())
    assert [s["name"] for s in resolved["stages"]] == ["open", "wall"]
    assert [o["name"] for o in resolved["stages"][1]["obstacles"]] == ["wall"]
    versions = json.loads((run / "versions.json").read_text())
    assert versions["mujoco"] == "4.0.1"
    dirty = versions.get("git_dirty")
    assert dirty is None or type(dirty) is bool  # a JSON boolean, not the text "False"
    machine = json.loads((run / "machine.json").read_text())  # the host: rates depend on it
    assert machine["logical_cpus"] == os.cpu_count() and machine["machine"] == platform.machine()
    assert machine["torch_cpu_capability"] == torch.backends.cpu.get_cpu_capability()
    # `device: auto` in config.yaml; which device the learner used is recorded beside the host
    assert machine["learner_device"] == ("cuda" if torch.cuda.is_available() else "cpu")
    r = CliRunner().invoke(app, ["evaluate", str(run), "--stage", "1", "--episodes", "3"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["stage"] == 1 and out["stage_name"] == "wall" and out["episodes"] == 3
    assert out["success"] * 3 in (0.0, 1.0, 2.0, 3.0)  # successes counted over the 3 rollouts
    again = CliRunner().invoke(app, ["evaluate", str(run), "--stage", "1", "--episodes", "3"])
    assert json.loads(again.stdout) == out  # deterministic rollouts from the evaluation's fixed seed
    evaluate_bad_input(run)
    import imageio.v2 as imageio

    video = tmp_path / "out" / "rollout.mp4"
    r = CliRunner().invoke(app, ["evaluate", str(run), "--episodes", "1", "--video", str(video)])
    assert r.exit_code == 0, r.output
    reader = imageio.get_reader(video)
    assert reader.count_frames() == 50 and reader.get_data(0).shape == (480, 480, 3)


def test_evaluate_latest_plays_the_latest_checkpoints_actor(tmp_path):
    from coher_kit.train.policy import PolicyError, load_policy

    run = tmp_path / "run"
    assert train("--run-dir", run, "--max-episodes", 6, "--seed", 2).exit_code == 0
    assert sorted(p.name for p in (run / "checkpoints").glob("ckpt_*")) == ["ckpt_000000004", "ckpt_000000006"]
    final, latest = load_policy(run, "final"), load_policy(run, "latest")
    assert latest.source == run / "checkpoints" / "ckpt_000000006" / "state.pt"
    for k, v in final.actor.state_dict().items():  # the run ended at its last checkpoint
        assert torch.equal(v, latest.actor.state_dict()[k]), k
    # `latest` follows the pointer: at 4 episodes the actor had had fewer updates
    (run / "checkpoints" / "latest").write_text("ckpt_000000004\n")
    early = load_policy(run, "latest")
    assert early.source.parent.name == "ckpt_000000004"
    assert any(not torch.equal(v, early.actor.state_dict()[k]) for k, v in final.actor.state_dict().items())
    again = CliRunner().invoke(app, ["evaluate", str(run), "--policy", "latest", "--episodes", "2", "--no-progress"])
    assert again.exit_code == 0, again.output
    assert json.loads(again.stdout)["policy"] == "checkpoints/ckpt_000000004/state.pt"
    # the sizes come from the checkpoint (a fork has no policy file before its first evaluation);
    # an older checkpoint without them takes the input size from the weights, checked against the env
    for f in ("policy_final.pt", "policy_best.pt"):
        (run / f).unlink()
    assert load_policy(run, "latest").obs_dims == final.obs_dims
    ckpt = run / "checkpoints" / "ckpt_000000004"
    state = torch.load(ckpt / "state.pt", weights_only=False)
    del state["obs_dims"]
    torch.save(state, ckpt / "state.pt")
    manifest = json.loads((ckpt / "manifest.json").read_text())
    manifest["sha256"]["state.pt"] = hashlib.sha256((ckpt / "state.pt").read_bytes()).hexdigest()
    (ckpt / "manifest.json").write_text(json.dumps(manifest))
    old = load_policy(run, "latest")
    assert old.obs_dims == (None, None, 4) and old.in_dim == sum(final.obs_dims[:2])
    r = CliRunner().invoke(app, ["evaluate", str(run), "--policy", "latest", "--episodes", "2", "--no-progress"])
    assert r.exit_code == 0 and json.loads(r.stdout)["success"] == json.loads(again.stdout)["success"], r.output
    from coher_kit.sim.env import StageEnv

    push = StageEnv(ROOT / "curricula" / "push.yaml", stage=0)
    try:
        with pytest.raises(PolicyError, match=r"observation and goal of 13 values together; .* gives 25 \+ 3"):
            old.check_fits(push, run)
    finally:
        push.close()
    # a checkpoint that does not match its manifest, and a run without checkpoints, are refused
    blob = run / "checkpoints" / "ckpt_000000004" / "state.pt"
    blob.write_bytes(blob.read_bytes()[:-1] + b"x")
    one_line_error(CliRunner().invoke(app, ["evaluate", str(run), "--policy", "latest"]),
                   "state.pt: does not match its manifest")
    shutil.rmtree(run / "checkpoints")
    with pytest.raises(PolicyError, match=r"no checkpoint yet .*try --policy final"):
        load_policy(run, "latest")


def evaluate_bad_input(run: Path):
    def ev(*args):
        return CliRunner().invoke(app, ["evaluate", *map(str, args)])

    one_line_error(ev(run, "--stage", 2), "'--stage': no stage '2' in curriculum 'reach_wall' (stages: 0 open, 1 wall)", 2)
    one_line_error(ev(run.parent / "nope"), "nope: no such run directory")
    one_line_error(ev(run, "--policy", "worst"), "'--policy': 'worst' is not one of 'final', 'best', 'latest'", 2)
    bad = run.parent / "bad"
    bad.mkdir()
    (bad / "curriculum.yaml").write_text(CURRICULUM.read_text())
    (bad / "policy_final.pt").write_bytes(b"not a policy")
    one_line_error(ev(bad), "policy_final.pt: unreadable policy")
    out = run.parent / "out"
    out.mkdir()
    one_line_error(ev(run, "--video", out / "v.txt"), "v.txt: the video is an mp4; give a file name ending in .mp4", 2)
    (out / "d.mp4").mkdir()
    one_line_error(ev(run, "--video", out / "d.mp4"), "d.mp4: is a directory", 2)
    (out / "notes").write_text("mine")
    one_line_error(ev(run, "--episodes", 1, "--video", out / "notes" / "v.mp4"), "v.mp4: cannot write the video: ")
    assert sorted(p.name for p in out.iterdir()) == ["d.mp4", "notes"]  # nothing left behind


def test_her_trains_directly_on_the_last_stage(tmp_path):
    r = train("--run-dir", tmp_path / "run", "--max-episodes", 4, "--method", "her")
    assert r.exit_code == 0, r.output
    assert "stopped at the budget on stage 1 'wall'" in r.stdout
    rows = (tmp_path / "run" / "metrics.csv").read_text().splitlines()[1:]
    assert [row.split(",")[2:4] for row in rows] == [["1", "wall"], ["1", "wall"]]
    assert (tmp_path / "run").name == "run" and json.loads((tmp_path / "run" / "run.json").read_text())["method"] == "her"


@pytest.mark.parametrize("args, message", [
    (["--method", "hgg2"], "'--method': 'hgg2' is not one of 'coher', 'her', 'hgg', 'cher'"),
    (["--config", FIXTURES / "unknown_key.yaml"], "unknown_key.yaml: unknown key 'learning_rate' (known: method,"),
    (["--config", FIXTURES / "bad_value.yaml"], "bad_value.yaml: gamma: Input should be less than 1"),
    (["--config", FIXTURES / "not_a_mapping.yaml"], "not_a_mapping.yaml: an override file must be a mapping"),
    (["--config", FIXTURES / "cher_too_many.yaml"],
     "cher_too_many.yaml: cher_selected: must not exceed cher_candidates (128): CHER selects from them"),
    (["--config", FIXTURES / "missing.yaml"], "missing.yaml: cannot read override file: No such file or directory"),
    (["--config", FIXTURES / "near_miss_key.yaml"], "near_miss_key.yaml: unknown key 'n_stepp' (did you mean 'n_step'? known:"),
    (["--config", FIXTURES / "malformed.yaml"], "malformed.yaml:3: not valid YAML: expected the node content"),
    (["--config", FIXTURES / "binary.yaml"], "binary.yaml: not a UTF-8 text file"),
    (["--seed", "-1"], "'--seed': Input should be greater than or equal to 0"),
    (["--device", "tpu"], "'--device': 'tpu' is not one of 'cpu', 'cuda'"),
    pytest.param(["--device", "cuda"], "--device cuda: no CUDA device is available to torch here",
                 marks=pytest.mark.skipif(torch.cuda.is_available(), reason="CUDA is present")),
])
def test_bad_options_give_one_line(tmp_path, args, message):
    r = train("--run-dir", tmp_path / "run", *args)
    one_line_error(r, message, 2 if message.startswith("'--") else 1)  # a bad value, or a bad file
    assert not (tmp_path / "run" / "run.json").exists()


def test_a_binary_curriculum_is_named_in_its_error(tmp_path):
    r = CliRunner().invoke(app, ["train", str(FIXTURES / "binary.yaml"), "--run-dir", str(tmp_path / "run")])
    one_line_error(r, "binary.yaml:1: <file>: not a UTF-8 text file")


def test_a_run_directory_holding_another_run_is_refused(tmp_path):
    run = tmp_path / "run"
    assert train("--run-dir", run, "--max-episodes", 2).exit_code == 0
    before = (run / "metrics.csv").read_text()
    one_line_error(train("--run-dir", run, "--max-episodes", 2), "already holds a run (task 'reach_wall', method coher, seed 0)")
    one_line_error(train("--run-dir", run, "--resume", "--seed", 5), "'seed' differs from the run being resumed")
    changed = tmp_path / "reach_wall.yaml"
    changed.write_text(CURRICULUM.read_text().replace("delta: 0.8", "delta: 0.7"))
    r = CliRunner().invoke(app, ["train", str(changed), "--run-dir", str(run), "--resume", "--no-progress"])
    one_line_error(r, "the curriculum file differs from the one this run was started with")
    # a config.yaml of an older version, without a key that came later: asking for another value
    # than the default it resumes with is refused too, not ignored
    cfg_text = (run / "config.yaml").read_text()
    (run / "config.yaml").write_text("".join(ln for ln in cfg_text.splitlines(True) if not ln.startswith("n_step:")))
    (tmp_path / "n3.yaml").write_text(TINY.read_text() + "\nn_step: 3\n")
    r = CliRunner().invoke(app, ["train", str(CURRICULUM), "--config", str(tmp_path / "n3.yaml"), "--run-dir", str(run),
                                 "--resume", "--no-progress"])
    one_line_error(r, "'n_step' differs from the run being resumed (1, the default: its config.yaml predates 'n_step')")
    (run / "config.yaml").write_text(cfg_text)
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    one_line_error(train("--run-dir", tmp_path / "other"), "directory is not empty and holds no coher-kit run")
    one_line_error(train("--run-dir", tmp_path / "empty", "--resume"), "no run to resume here")
    assert (run / "metrics.csv").read_text() == before  # nothing lost


def test_corrupt_checkpoint_is_reported_with_the_way_out(tmp_path):
    run = tmp_path / "run"
    assert train("--run-dir", run, "--max-episodes", 4).exit_code == 0
    latest = run / "checkpoints" / (run / "checkpoints" / "latest").read_text().strip()
    data = bytearray((latest / "state.pt").read_bytes())
    data[len(data) // 2] ^= 0xFF
    (latest / "state.pt").write_bytes(bytes(data))
    r = train("--run-dir", run, "--resume", "--max-episodes", 6)
    one_line_error(r, "ckpt_000000004: corrupt checkpoint (state.pt does not match its checksum); "
                      "delete it to resume from ckpt_000000000")


def test_corrupt_events_file_is_reported_on_resume_and_left_as_it_was(tmp_path):
    run = tmp_path / "run"
    assert train("--run-dir", run, "--max-episodes", 4).exit_code == 0
    events = run / "events.jsonl"
    assert events.read_text() == ""  # no shift in 4 episodes: there from the start, empty
    corrupt = '{"event": "resumed", "episodes": 2, "changed": {}}\n{"event": "shift", "episodes": 3\n'  # cut short
    events.write_text(corrupt)
    metrics = (run / "metrics.csv").read_text()
    one_line_error(train("--run-dir", run, "--resume", "--max-episodes", 6), "events.jsonl:2: not a JSON line")
    assert events.read_text() == corrupt  # not truncated or rewritten
    assert (run / "metrics.csv").read_text() == metrics


def _spawn(run: Path, episodes: int) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "coher_kit.cli", "train", str(CURRICULUM), "--config", str(TINY),
           "--run-dir", str(run), "--max-episodes", str(episodes), "--no-progress"]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"}, start_new_session=True)


def _latest(run: Path) -> str:
    try:
        return (run / "checkpoints" / "latest").read_text().strip()
    except OSError:
        return ""


def _wait_for_checkpoint(run: Path, name: str, proc: subprocess.Popen, timeout_s: float = 120) -> None:
    """Until the `latest` pointer names `name` or a later checkpoint (the directory alone may
    exist a moment before the pointer moves: a kill then resumes from the previous one)."""
    t0 = time.time()
    while _latest(run) < name:
        assert proc.poll() is None, proc.communicate()
        assert time.time() - t0 < timeout_s, "no checkpoint appeared"
        time.sleep(0.05)


def test_resume_after_a_kill_continues_from_the_last_checkpoint(tmp_path):
    run = tmp_path / "run"
    proc = _spawn(run, 400)
    _wait_for_checkpoint(run, "ckpt_000000008", proc)
    os.killpg(proc.pid, signal.SIGKILL)  # no chance to clean up: the worst case
    proc.wait()
    ck = run / "checkpoints" / (run / "checkpoints" / "latest").read_text().strip()
    at = int(ck.name.split("_")[1])
    # a budget beyond wherever the kill landed: the resumed run always trains on
    trainer = prepare_training(CURRICULUM, run_dir=run, resume=True, max_episodes=at + 6)
    try:
        assert at >= 8 and trainer.state.episodes == at and trainer.state.stage == 0
        assert trainer.replay.episodes_added == at and trainer.env_steps == at * 50
        with np.load(ck / "replay.npz") as z:
            assert np.array_equal(trainer.replay.obs[: trainer.replay.size], z["obs"])
        assert trainer.cfg.hidden_sizes == (32, 32)  # the run's own config, not the defaults
        assert [int(r["episodes"]) for r in trainer.run_dir.read_metrics()] == list(range(2, at + 1, 2))
        res = trainer.run()
        assert res.state.episodes == at + 6
    finally:
        trainer.close()
    eps = [int(r["episodes"]) for r in trainer.run_dir.read_metrics()]
    assert eps == sorted(set(eps)) and eps[-1] == at + 6


def test_ctrl_c_saves_a_checkpoint_and_exits_cleanly(tmp_path):
    run = tmp_path / "run"
    proc = _spawn(run, 400)
    _wait_for_checkpoint(run, "ckpt_000000004", proc)
    os.killpg(proc.pid, signal.SIGINT)  # the terminal sends it to the whole process group
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, (out, err)
    assert "Traceback" not in err
    last = err.strip().splitlines()[-1]
    assert last.startswith("interrupted: saved a checkpoint at episode ") and last.endswith("continue with --resume")
    episodes = int(last.split("episode ")[1].split(";")[0])
    assert (run / "checkpoints" / (run / "checkpoints" / "latest").read_text().strip()).name == f"ckpt_{episodes:09d}"
    r = train("--run-dir", run, "--resume", "--max-episodes", episodes + 2)
    assert r.exit_code == 0, r.output
    assert f"after {episodes + 2} episodes" in r.stdout
    # a finished run (budget) goes on with a larger budget
    r = train("--run-dir", run, "--resume", "--max-episodes", episodes + 4)
    assert r.exit_code == 0 and f"after {episodes + 4} episodes" in r.stdout, r.output


@pytest.mark.parametrize("collector", ["thread", "process"])
def test_sigterm_to_the_process_group_saves_a_checkpoint_like_ctrl_c(tmp_path, collector):
    # a batch scheduler's preemption or a service manager stops the whole group with SIGTERM: the
    # env workers or the collector process must outlive it, since the checkpoint asks them for state
    config = tmp_path / "config.yaml"
    config.write_text(TINY.read_text() + f"collector: {collector}\n")
    run = tmp_path / "run"
    cmd = [sys.executable, "-m", "coher_kit.cli", "train", str(CURRICULUM), "--config", str(config),
           "--run-dir", str(run), "--max-episodes", "400", "--no-progress"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"}, start_new_session=True)
    _wait_for_checkpoint(run, "ckpt_000000004", proc)
    os.killpg(proc.pid, signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGTERM, (out, err)
    assert "Traceback" not in err
    last = err.strip().splitlines()[-1]
    assert last.startswith("terminated (SIGTERM): saved a checkpoint at episode "), err
    episodes = int(last.split("episode ")[1].split(";")[0])
    assert (run / "checkpoints" / "latest").read_text().strip() == f"ckpt_{episodes:09d}"
    r = CliRunner().invoke(app, ["train", str(CURRICULUM), "--config", str(config), "--no-progress", "--run-dir",
                                 str(run), "--resume", "--max-episodes", str(episodes + 2)])
    assert r.exit_code == 0 and f"after {episodes + 2} episodes" in r.stdout, r.output


def test_missing_or_invalid_curriculum_gives_one_line(tmp_path):
    r = CliRunner().invoke(app, ["train", str(tmp_path / "nope.yaml"), "--run-dir", str(tmp_path / "run")])
    one_line_error(r, "nope.yaml:1: <file>: no such file")  # the curriculum loader's message, as validate's
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\ntask: reach\n")
    r = CliRunner().invoke(app, ["train", str(bad), "--run-dir", str(tmp_path / "run")])
    one_line_error(r, "bad.yaml:1: <root>: missing required key 'episode_steps'")
    assert not (tmp_path / "run").exists()


def test_a_resumed_session_that_saved_nothing_leaves_no_record_when_the_run_resumes_again(tmp_path):
    # a 5 m success radius: every test rollout succeeds, so stage 'open' is passed at the first
    # evaluation (episode 2); 'wall' needs success > 1.0 and is never passed: the run shifts once
    easy = tmp_path / "easy.yaml"
    easy.write_text(CURRICULUM.read_text().replace("distance_threshold_m: 0.05", "distance_threshold_m: 5.0")
                    .replace("delta: 0.8", "delta: 1.0"))
    tiny = tmp_path / "tiny.yaml"
    tiny.write_text(TINY.read_text() + 'promotion: ">"\n')
    run = tmp_path / "run"
    r = CliRunner().invoke(app, ["train", str(easy), "--config", str(tiny), "--no-progress", "--run-dir", str(run),
                                 "--max-episodes", "4"])
    assert r.exit_code == 0, r.output  # checkpoint at 4
    own = [json.loads(x) for x in (run / "events.jsonl").read_text().splitlines()]
    assert [(e["event"], e["episodes"]) for e in own] == [("shift", 2)]
    one_env = tmp_path / "one_env.yaml"
    one_env.write_text(tiny.read_text().replace("num_envs: 2", "num_envs: 1"))
    # a session resumes with one env copy and dies before its next checkpoint
    prepare_training(easy, run_dir=run, resume=True, config=one_env, max_episodes=8).close()
    events = [json.loads(x) for x in (run / "events.jsonl").read_text().splitlines()]
    assert [e["changed"] for e in events if e["event"] == "resumed"] == [{"num_envs": [2, 1], "max_episodes": [4, 8]}]
    # the next session resumes from the same checkpoint with the run's own settings
    trainer = prepare_training(easy, run_dir=run, resume=True, config=tiny, max_episodes=8)
    try:
        assert trainer.cfg.num_envs == 2
    finally:
        trainer.close()
    events = [json.loads(x) for x in (run / "events.jsonl").read_text().splitlines()]
    assert events[:-1] == own  # the run's own events stay, in order; the dead session's record is gone
    assert events[-1]["event"] == "resumed" and events[-1]["changed"] == {"max_episodes": [4, 8]}
