"""Sweeps of tiny real training runs: locally (with interruption and restart) and through Ray."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from coher_kit.sweep.sweep import SweepError, _budget, parse_seeds, run_sweep, run_state
from coher_kit.sweep.report import build_report

ROOT = Path(__file__).resolve().parents[2]
CURRICULUM = ROOT / "curricula" / "reach_wall.yaml"
TINY = {"warmup_steps": 100, "batches_per_episode": 2, "batch_size": 32, "eval_every_episodes": 2,
        "test_rollouts": 2, "num_envs": 1, "hidden_sizes": [16, 16], "buffer_episodes": 100,
        "checkpoint_every_episodes": 2, "torch_threads": 1}


@pytest.fixture()
def tiny_config(tmp_path):
    p = tmp_path / "tiny.yaml"
    p.write_text(json.dumps(TINY))  # JSON is YAML
    return p


def test_parse_seeds():
    assert parse_seeds("0-3,7,2") == [0, 1, 2, 3, 7]
    with pytest.raises(SweepError, match="'x' is not a seed"):
        parse_seeds("1,x")
    with pytest.raises(SweepError, match="runs backwards"):
        parse_seeds("5-2")


def test_the_episode_budget_is_read_from_the_train_arguments_in_either_spelling(tmp_path):
    plain, budget = tmp_path / "plain.yaml", tmp_path / "budget.yaml"
    plain.write_text("batch_size: 64\n")
    budget.write_text("batch_size: 64\nmax_episodes: 30\n")
    assert _budget(["--config", str(budget), "--max-episodes", "40"]) == 40  # the command line wins, as in train
    assert _budget(["--max-episodes=40", "--config", str(plain)]) == 40
    assert _budget(["--config", str(plain)]) is None
    assert _budget([f"--config={budget}"]) == 30
    assert _budget([]) is None
    with pytest.raises(SweepError, match="missing.yaml: cannot read override file"):
        _budget(["--config", str(tmp_path / "missing.yaml")])
    with pytest.raises(SweepError, match="--max-episodes: expected a whole number of episodes, got 'x'"):
        _budget(["--max-episodes", "x"])
    with pytest.raises(SweepError, match="got ''"):
        _budget(["--max-episodes"])


def test_local_sweep_runs_every_pair_then_skips_them(tmp_path, tiny_config):
    out = tmp_path / "sweep"
    extra = ["--max-episodes", "4", "--config", str(tiny_config)]
    lines = []
    result = run_sweep(CURRICULUM, ["coher", "her"], [0, 1], out, workers=2, extra=extra, echo=lines.append)
    assert sorted(result["done"]) == ["coher_seed_0", "coher_seed_1", "her_seed_0", "her_seed_1"]
    assert not result["failed"]
    for m in ("coher", "her"):
        for s in (0, 1):
            summary = json.loads((out / m / f"seed_{s}" / "summary.json").read_text())
            assert (summary["method"], summary["seed"], summary["episodes"]) == (m, s, 4)
    assert "4/4 done" in lines[-1]
    again = run_sweep(CURRICULUM, ["coher", "her"], [0, 1], out, workers=2, extra=extra, echo=lines.append)
    assert len(again["skipped"]) == 4 and not again["done"]
    # a larger budget continues the runs that stopped at the old one
    ident = (out / "her" / "seed_1" / "run.json").read_text()
    more = ["--max-episodes", "6", "--config", str(tiny_config)]
    grown = run_sweep(CURRICULUM, ["her"], [1], out, workers=1, extra=more, echo=lines.append)
    assert grown["done"] == ["her_seed_1"], lines[-3:]
    assert json.loads((out / "her" / "seed_1" / "summary.json").read_text())["episodes"] == 6
    assert (out / "her" / "seed_1" / "run.json").read_text() == ident
    assert "resuming" in (out / "logs" / "her_seed_1.log").read_text()
    # ... and so does a larger budget given in the --config file
    bigger = tmp_path / "bigger.yaml"
    bigger.write_text(json.dumps({**TINY, "max_episodes": 8}))
    grown = run_sweep(CURRICULUM, ["her"], [1], out, workers=1, extra=["--config", str(bigger)], echo=lines.append)
    assert grown["done"] == ["her_seed_1"] and json.loads((out / "her" / "seed_1" / "summary.json").read_text())["episodes"] == 8
    # runs of another version of the curriculum file are not taken for this one's
    edited = tmp_path / "edited" / CURRICULUM.name
    edited.parent.mkdir()
    edited.write_text(CURRICULUM.read_text().replace("delta: 0.8", "delta: 0.7"))
    with pytest.raises(SweepError, match=f"seed_0: trained on another version of {CURRICULUM.name}"):
        run_sweep(edited, ["coher"], [0], out, workers=1, extra=extra, echo=lines.append)
    doc = build_report([out], tmp_path / "report")  # the report reads what the sweep wrote
    assert {r["method"] for r in doc["table1"]} == {"coher", "her"}


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
def test_interrupted_sweep_resumes_unfinished_runs(tmp_path, tiny_config, sig):
    out = tmp_path / "sweep"
    cmd = [sys.executable, "-m", "coher_kit.cli", "sweep", str(CURRICULUM), "--methods", "coher", "--seeds", "0-1",
           "--workers", "2", "--max-episodes", "60", "--config", str(tiny_config), "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    runs = [out / "coher" / "seed_0", out / "coher" / "seed_1"]
    deadline = time.monotonic() + 120
    while not all(run_state(r) != "new" for r in runs):
        assert proc.poll() is None, proc.stdout.read()
        assert time.monotonic() < deadline, "runs never wrote a checkpoint"
        time.sleep(0.2)
    proc.send_signal(sig)
    text, _ = proc.communicate(timeout=120)
    assert proc.returncode == 130, text
    assert "interrupted" in text
    states = [run_state(r) for r in runs]
    assert "resume" in states, states  # at least one was stopped midway, with a checkpoint
    before = {r: json.loads((r / "run.json").read_text()) for r in runs if run_state(r) == "resume"}
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for r in runs:
        assert json.loads((r / "summary.json").read_text())["episodes"] == 60
    for r, ident in before.items():  # resumed in place, not started over
        assert json.loads((r / "run.json").read_text()) == ident
        assert "resuming" in (out / "logs" / f"coher_{r.name}.log").read_text()


def test_ray_sweep_gathers_runs(tmp_path, tiny_config):
    import ray  # a test extra: missing means a broken install, not a skip
    out = tmp_path / "sweep"
    extra = ["--max-episodes", "4", "--config", str(tiny_config)]
    try:
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
                 runtime_env={"env_vars": {"PYTHONPATH": str(ROOT)}})
        result = run_sweep(CURRICULUM, ["coher"], [0, 1], out, ray_address="local", extra=extra, echo=lambda s: None)
    finally:
        ray.shutdown()
    assert sorted(result["done"]) == ["coher_seed_0", "coher_seed_1"], result
    for s in (0, 1):
        run = out / "coher" / f"seed_{s}"
        assert run_state(run) == "done" and (run / "metrics.csv").is_file()
        assert "training reach_wall" in (out / "logs" / f"coher_seed_{s}.log").read_text()


def test_gpus_per_run_is_what_ray_reserves_and_needs_ray(tmp_path, monkeypatch):
    import ray

    asked, said = {}, []

    class Task:  # stops the sweep at its first task, once it has asked Ray for it
        def remote(self, *args):
            asked["hide_gpus"] = args[5]  # (name, text, spec, blob, extra, hide_gpus, runtime)
            raise RuntimeError("asked")

    def remote(**options):
        asked.update(options)
        return lambda fn: Task()

    monkeypatch.setattr(ray, "remote", remote)
    monkeypatch.setattr(ray, "is_initialized", lambda: True)
    monkeypatch.setattr(ray, "cluster_resources", lambda: {"CPU": 2.0, "GPU": 1.0})
    for gpus, hide in ((0.0, True), (0.25, False), (1, False)):
        with pytest.raises(RuntimeError, match="asked"):
            run_sweep(CURRICULUM, ["coher"], [0], tmp_path / "s", ray_address="local", echo=said.append,
                      gpus_per_run=gpus)
        # 0: the training process is given no GPU (Ray >= 2.4x no longer hides them itself)
        assert asked == {"num_cpus": 1, "num_gpus": gpus, "hide_gpus": hide}
    assert not [s for s in said if s.startswith("warning")]
    with pytest.raises(RuntimeError, match="asked"):
        run_sweep(CURRICULUM, ["coher"], [0], tmp_path / "s", ray_address="local", echo=said.append, gpus_per_run=2)
    assert said[-1] == "warning: the Ray cluster has 1 GPUs now, each run asks for 2: the runs wait until enough GPUs join"
    with pytest.raises(SweepError, match="--gpus-per-run needs --ray-address"):
        run_sweep(CURRICULUM, ["coher"], [0], tmp_path / "s", gpus_per_run=1, echo=lambda s: None)
    for bad, message in ((-1, "must be a finite number of 0 or more, got -1"), (float("nan"), "got nan"),
                         (float("inf"), "got inf"), (1e-5, "fractions from 0.0001 to 1 or whole GPUs, got 1e-05"),
                         (1.5, "whole GPUs, got 1.5")):
        with pytest.raises(SweepError, match=f"--gpus-per-run: .*{message}"):
            run_sweep(CURRICULUM, ["coher"], [0], tmp_path / "t", ray_address="local", gpus_per_run=bad,
                      echo=lambda s: None)
    assert not (tmp_path / "t").exists()


def test_a_ray_task_that_reserved_no_gpu_trains_without_one(tmp_path, monkeypatch):
    from coher_kit.sweep import sweep as sweep_mod
    from coher_kit.sweep.sweep import RunSpec, ray_train

    envs = []

    def run(cmd, env=None, **kw):
        envs.append(env)
        return subprocess.CompletedProcess(cmd, 1, "", "stopped here")

    monkeypatch.setattr(sweep_mod.subprocess, "run", run)
    monkeypatch.setenv("CUDA_VISIBLE_DEVICES", "0,1")
    for hide in (True, False):
        assert ray_train(CURRICULUM.name, CURRICULUM.read_text(), RunSpec("coher", 0), None, [], hide)[0] == 1
    assert envs[0]["CUDA_VISIBLE_DEVICES"] == "" and envs[0]["PATH"] == os.environ["PATH"]
    assert envs[1] is None  # the task's own environment: the GPUs Ray gave it


def test_out_must_be_new_empty_or_a_sweep(tmp_path):
    from coher_kit.sweep.sweep import _check_sweep_dir

    run = tmp_path / "run"
    run.mkdir()
    (run / "run.json").write_text("{}")
    with pytest.raises(SweepError, match="holds a single training run"):
        run_sweep(CURRICULUM, ["coher"], [0], run, echo=lambda s: None)
    junk = tmp_path / "junk"
    junk.mkdir()
    (junk / "notes.txt").write_text("mine")
    with pytest.raises(SweepError, match="not empty and holds no coher-kit sweep"):
        run_sweep(CURRICULUM, ["coher"], [0], junk, echo=lambda s: None)
    assert sorted(p.name for p in junk.iterdir()) == ["notes.txt"] and sorted(p.name for p in run.iterdir()) == ["run.json"]
    for fine in ("logs", "her"):  # a sweep's folders, beside the user's own files
        d = tmp_path / f"ok_{fine}"
        (d / fine).mkdir(parents=True)
        (d / "notes.txt").write_text("mine")
        _check_sweep_dir(d)
    (tmp_path / "hidden" / ".gather").mkdir(parents=True)  # only a gather's scratch folder: a sweep's
    _check_sweep_dir(tmp_path / "hidden")
    _check_sweep_dir(tmp_path / "new")


def test_an_unreachable_ray_address_is_one_line_not_a_hang(tmp_path):
    import socket

    from coher_kit.sweep.sweep import _check_reachable

    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()  # nothing listens there now
    with pytest.raises(SweepError, match=f"--ray-address 127.0.0.1:{port}: no Ray cluster answers there"):
        _check_reachable(f"127.0.0.1:{port}", timeout_s=2)
    with pytest.raises(SweepError, match="no Ray cluster answers there"):
        _check_reachable(f"ray://127.0.0.1:{port}", timeout_s=2)
    with pytest.raises(SweepError, match="no Ray cluster answers there"):  # and before anything is written
        run_sweep(CURRICULUM, ["coher"], [0], tmp_path / "sw", ray_address=f"127.0.0.1:{port}", echo=lambda s: None)
    assert not (tmp_path / "sw").exists()
    _check_reachable("::1")  # an unbracketed IPv6 address: left to Ray
    _check_reachable("auto")  # Ray's own lookup: not checked here
    listening = socket.socket()  # accepts TCP, speaks no gRPC (Ray's GCS does): refused before ray.init
    listening.bind(("127.0.0.1", 0))
    listening.listen()
    try:
        with pytest.raises(SweepError, match="does not speak gRPC"):
            _check_reachable(f"127.0.0.1:{listening.getsockname()[1]}", timeout_s=2)
    finally:
        listening.close()
    grpc = pytest.importorskip("grpc")  # installed with Ray
    from concurrent.futures import ThreadPoolExecutor

    server = grpc.server(ThreadPoolExecutor(1))
    port = server.add_insecure_port("127.0.0.1:0")
    server.start()
    try:
        _check_reachable(f"127.0.0.1:{port}")  # a gRPC server answers: left to ray.init
    finally:
        server.stop(None)


def test_sweep_command_bad_input(tmp_path):
    from typer.testing import CliRunner

    from coher_kit.cli import app

    r = CliRunner().invoke(app, ["sweep", str(CURRICULUM), "--methods", "coher,ppo", "--out", str(tmp_path)])
    assert r.exit_code == 2 and "Invalid value for '--methods': unknown method 'ppo'" in r.output
    r = CliRunner().invoke(app, ["sweep", str(CURRICULUM), "--seeds", "3-1", "--out", str(tmp_path)])
    assert r.exit_code == 2 and "runs backwards" in r.output
    (tmp_path / "file").write_text("mine")
    r = CliRunner().invoke(app, ["sweep", str(CURRICULUM), "--out", str(tmp_path / "file")])
    assert r.exit_code == 1 and isinstance(r.exception, SystemExit)
    assert f"--out {tmp_path / 'file'}: is a file, not a sweep directory" in r.output
    assert (tmp_path / "file").read_text() == "mine"
    bad = tmp_path / "bad.yaml"
    bad.write_text("n_stepp: 3\n")
    r = CliRunner().invoke(app, ["sweep", str(CURRICULUM), "--config", str(bad), "--out", str(tmp_path / "sw")])
    assert r.exit_code == 1 and isinstance(r.exception, SystemExit)
    assert r.stderr.strip().startswith(f"error: coher-kit sweep: {bad}: unknown key 'n_stepp' (did you mean 'n_step'?")
    assert len(r.stderr.strip().splitlines()) == 1 and not (tmp_path / "sw").exists()  # no run started
    bad.write_text("seed: -3\nmethod: her\n")  # each run's --seed and --method replace these, as in train
    r = CliRunner().invoke(app, ["sweep", str(CURRICULUM), "--config", str(bad), "--seeds", "0", "--out", str(tmp_path / "sw"),
                                 "--ray-address", "127.0.0.1:1"])
    assert "seed" not in r.stderr and "no Ray cluster answers there" in r.stderr  # past the --config check


@pytest.mark.slow
def test_one_command_sweeps_the_demo_curriculum_and_writes_the_report(tmp_path):
    """`coher-kit sweep ... --report`: real (short) training runs of COHER and HER on the demo
    curriculum, then the paper-style report of them."""
    import yaml

    settings = yaml.safe_load((ROOT / "tests" / "train" / "fixtures" / "learn.yaml").read_text())
    settings.update({"num_envs": 1, "torch_threads": 1})  # one run per core
    cfg = tmp_path / "demo.yaml"
    cfg.write_text(yaml.safe_dump(settings))
    out = tmp_path / "demo_sweep"
    proc = subprocess.run(
        [sys.executable, "-m", "coher_kit.cli", "sweep", str(CURRICULUM), "--methods", "coher,her", "--seeds", "0-1",
         "--workers", "2", "--config", str(cfg), "--out", str(out), "--report"],
        capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    stats = json.loads((out / "report" / "stats.json").read_text())
    assert sorted((r["method"], r["seed"]) for r in stats["runs"]) == [("coher", 0), ("coher", 1), ("her", 0), ("her", 1)]
    coher = next(row for row in stats["table1"] if row["method"] == "coher")
    assert coher["solved"] >= 1, stats["runs"]  # the demo curriculum is learnt within the budget
    for name in ("report.md", "report.html", "table1.csv", "fig_success.png", "fig_episodes.svg", "fig_stages.png"):
        assert (out / "report" / name).stat().st_size > 0
    assert "coher:" in proc.stdout and "wrote" in proc.stdout


def test_gathering_a_run_replaces_it_whole_even_beside_leftovers(tmp_path):
    from coher_kit.sweep.sweep import _tar_dir, _untar_into

    src = tmp_path / "remote" / "seed_0"
    src.mkdir(parents=True)
    (src / "run.json").write_text('{"new": true}')
    dest = tmp_path / "sweep" / "coher" / "seed_0"
    dest.mkdir(parents=True)
    (dest / "run.json").write_text('{"new": false}')
    (dest / "stale.txt").write_text("from the earlier copy")
    (dest.parent / "seed_0.old").mkdir()  # left by an older version's gather that was stopped
    (dest.parent / "seed_0.old" / "x").write_text("x")
    _untar_into(_tar_dir(src), dest)
    assert sorted(p.name for p in dest.iterdir()) == ["run.json"] and json.loads((dest / "run.json").read_text())["new"]
    _untar_into(_tar_dir(src), dest)  # a second gather of the same run
    assert sorted(p.name for p in dest.parent.iterdir()) == ["seed_0", "seed_0.old"]  # no scratch left
