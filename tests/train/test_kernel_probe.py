"""`cpu_linear: auto`: the runtime profiles' kernels chosen by a probe on this machine, kept per machine,
recorded in the run and kept by a resume."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from coher_kit.cli import app
from coher_kit.train.runtime import PROFILES, kernels

ROOT = Path(__file__).resolve().parents[2]
TINY = Path(__file__).parent / "fixtures" / "tiny.yaml"


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    return tmp_path / "cache" / "coher-kit" / "kernel_probe.json"


@pytest.mark.parametrize("blas_s, onednn_s, choice", [(0.10, 0.05, "onednn"), (0.10, 0.095, "blas"),
                                                      (0.10, 0.12, "blas")])
def test_the_faster_kernel_is_chosen_by_a_margin(cache, monkeypatch, blas_s, onednn_s, choice):
    monkeypatch.setattr(kernels, "onednn_available", lambda: True)
    monkeypatch.setattr(kernels, "_probe_rounds", lambda threads: ([blas_s] * 5, [onednn_s] * 5))
    r = kernels.probe_cpu_linear(1)
    assert (r["choice"], r["cached"], r["speedup"]) == (choice, False, round(blas_s / onednn_s, 3))


def test_the_choice_is_kept_per_machine_and_thread_count(cache, monkeypatch):
    calls = []
    monkeypatch.setattr(kernels, "onednn_available", lambda: True)
    monkeypatch.setattr(kernels, "_probe_rounds", lambda threads: calls.append(threads) or ([0.2] * 3, [0.1] * 3))
    first = kernels.probe_cpu_linear(1)
    again = kernels.probe_cpu_linear(1)
    assert calls == [1] and again == {**first, "cached": True}
    kernels.probe_cpu_linear(2)
    assert calls == [1, 2] and len(json.loads(cache.read_text())) == 2
    cache.write_text("{not json")  # a damaged cache is probed again and rewritten
    assert kernels.probe_cpu_linear(1)["cached"] is False and calls == [1, 2, 1]
    assert len(json.loads(cache.read_text())) == 1


def test_the_real_probe_times_both_kernels(cache):
    if not kernels.onednn_available():
        pytest.skip("this torch has no oneDNN")
    blas, onednn = kernels._probe_rounds(1, pairs=2)
    assert len(blas) == len(onednn) == 2 and min(blas + onednn) > 0


def test_a_new_run_records_the_probe_and_a_resume_keeps_its_kernels(cache, monkeypatch, tmp_path):
    assert all(p.values.get("cpu_linear") == "auto" for p in PROFILES.values())
    monkeypatch.setattr(kernels, "onednn_available", lambda: True)
    monkeypatch.setattr(kernels, "_probe_rounds", lambda threads: ([0.3] * 3, [0.1] * 3))
    run = tmp_path / "run"
    args = ["train", str(ROOT / "curricula" / "reach_wall.yaml"), "--config", str(TINY), "--no-progress",
            "--run-dir", str(run)]
    r = CliRunner().invoke(app, [*args, "--max-episodes", "4", "--runtime", "one-core"])
    assert r.exit_code == 0, r.output
    record = json.loads((run / "runtime.json").read_text())
    assert record["values"]["cpu_linear"] == "onednn" and record["kernel_probe"]["speedup"] == 3.0
    assert yaml.safe_load((run / "config.yaml").read_text())["cpu_linear"] == "onednn"
    # the machine's probe now says blas: the resumed run keeps the kernels it started with
    cache.unlink()
    monkeypatch.setattr(kernels, "_probe_rounds", lambda threads: ([0.1] * 3, [0.3] * 3))
    r = CliRunner().invoke(app, [*args, "--max-episodes", "8", "--resume", "--runtime", "one-core"])
    assert r.exit_code == 0, r.output
    assert yaml.safe_load((run / "config.yaml").read_text())["cpu_linear"] == "onednn"


def test_a_kernel_set_by_hand_is_not_probed(cache, monkeypatch, tmp_path):
    monkeypatch.setattr(kernels, "_probe_rounds", lambda threads: pytest.fail("probed"))
    run = tmp_path / "run"
    r = CliRunner().invoke(app, ["train", str(ROOT / "curricula" / "reach_wall.yaml"), "--config", str(TINY),
                                 "--no-progress", "--run-dir", str(run), "--max-episodes", "2",
                                 "--set", "cpu_linear=blas"])
    assert r.exit_code == 0, r.output
    record = json.loads((run / "runtime.json").read_text())
    assert record["values"]["cpu_linear"] == "blas" and "kernel_probe" not in record


def test_runs_that_start_together_probe_once(cache, monkeypatch):
    import threading
    import time

    calls = []

    def slow(threads):
        calls.append(threads)
        time.sleep(0.3)
        return [0.2] * 3, [0.1] * 3

    monkeypatch.setattr(kernels, "onednn_available", lambda: True)
    monkeypatch.setattr(kernels, "_probe_rounds", slow)
    results = []
    workers = [threading.Thread(target=lambda: results.append(kernels.probe_cpu_linear(1))) for _ in range(3)]
    for w in workers:
        w.start()
    for w in workers:
        w.join()
    assert calls == [1] and sorted(r["cached"] for r in results) == [False, True, True]
    assert {r["choice"] for r in results} == {"onednn"}
