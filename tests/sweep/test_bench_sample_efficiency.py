"""benchmarks/bench_sample_efficiency.py: results of runs whose directories are gone are kept."""

import json
import subprocess
import sys
from pathlib import Path

import yaml

from tests.sweep.fixtures import make_run

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "benchmarks" / "bench_sample_efficiency.py"


def collect(runs_root: Path, out: Path, seeds: str, config: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), "--collect", "--methods", "coher", "--seeds", seeds,
                           "--config", str(config), "--runs-root", str(runs_root), "--out", str(out)],
                          capture_output=True, text=True, cwd=REPO, timeout=300)


def test_a_seed_added_on_a_fresh_checkout_keeps_the_earlier_seeds(tmp_path):
    config = tmp_path / "cfg.yaml"
    config.write_text(yaml.safe_dump({"n_step": 3}))
    out = tmp_path / "results.json"
    first = tmp_path / "session_a"
    make_run(first / "push", "coher", 0, [100, 200, 300, 400])
    make_run(first / "push", "coher", 1, [100, 200, 300, 600])
    p = collect(first, out, "0-1", config)
    assert p.returncode == 0, p.stderr
    assert json.loads(out.read_text())["methods"]["coher"]["median"] == 500.0

    # next session: runs/ is gone, seed 2 is trained alone into the same file
    second = tmp_path / "session_b"
    seed2 = make_run(second / "push", "coher", 2, [100, 200, 300, 1000])
    (seed2 / "machine.json").write_text(json.dumps({"cpu_model": "host B"}))
    p = collect(second, out, "0-2", config)
    assert p.returncode == 0, p.stderr
    d = json.loads(out.read_text())
    assert [(r["seed"], r["episodes"], r.get("recorded_earlier", False)) for r in d["runs"]] == [
        (0, 400, True), (1, 600, True), (2, 1000, False)]
    assert d["methods"]["coher"]["median"] == 600.0 and d["methods"]["coher"]["solved"] == 3
    assert d["complete"] is True
    # each run's host (from its run directory; the earlier records kept theirs: none then) and the collector's
    assert [r["machine"] for r in d["runs"]] == [None, None, {"cpu_model": "host B"}]
    assert d["machine"]["logical_cpus"] >= 1
    assert "recorded earlier (no run directory here): coher seed 0, coher seed 1" in p.stdout

    # a run directory on disk replaces its earlier record
    make_run(second / "push", "coher", 0, [100, 200, 300, 350])
    p = collect(second, out, "0-2", config)
    d = json.loads(out.read_text())
    assert [(r["seed"], r["episodes"], r.get("recorded_earlier", False)) for r in d["runs"]] == [
        (0, 350, False), (1, 600, True), (2, 1000, False)]


def test_records_of_other_settings_are_not_carried_over(tmp_path):
    out = tmp_path / "results.json"
    a, b = tmp_path / "cfg_a.yaml", tmp_path / "cfg_b.yaml"
    a.write_text(yaml.safe_dump({"n_step": 3}))
    b.write_text(yaml.safe_dump({"n_step": 1}))
    make_run(tmp_path / "one" / "push", "coher", 0, [100, 200, 300, 400])
    assert collect(tmp_path / "one", out, "0", a).returncode == 0
    make_run(tmp_path / "two" / "push", "coher", 1, [100, 200, 300, 800])
    p = collect(tmp_path / "two", out, "0-1", b)
    assert p.returncode == 0, p.stderr
    d = json.loads(out.read_text())
    assert [r["seed"] for r in d["runs"]] == [1] and d["complete"] is False
    assert d["config_overrides"] == {"n_step": 1}


def test_summary_gives_the_median_of_all_runs_while_slow_runs_are_unfinished(tmp_path):
    config = tmp_path / "cfg.yaml"
    config.write_text(yaml.safe_dump({"n_step": 3}))
    root = tmp_path / "runs"
    for seed, last in ((0, 400), (1, 500), (2, 600)):
        make_run(root / "push", "coher", seed, [100, 200, 300, last])
    for seed, played in ((3, 550), (4, 700)):  # still training: no summary.json yet
        (make_run(root / "push", "coher", seed, None, episodes=played) / "summary.json").unlink()
    out = tmp_path / "results.json"
    p = collect(root, out, "0-4", config)
    assert p.returncode == 0, p.stderr
    s = json.loads(out.read_text())["methods"]["coher"]
    assert (s["median"], s["median_all"], s["median_all_exact"]) == (500.0, 550.0, False)
    assert "coher median of all runs >= 550.0 episodes, of the solved ones 500.0 (solved 3/5)" in p.stdout


def test_a_forked_run_says_where_its_first_episodes_come_from(tmp_path):
    config = tmp_path / "cfg.yaml"
    config.write_text(yaml.safe_dump({"n_step": 3}))
    out = tmp_path / "results.json"
    make_run(tmp_path / "runs" / "push", "coher", 0, [100, 200, 300, 400])
    forked = make_run(tmp_path / "runs" / "push", "coher", 1, [100, 200, 300, 600])
    with (forked / "events.jsonl").open("a") as f:
        f.write(json.dumps({"event": "forked", "episodes": 100, "from_run": "elsewhere/seed_1",
                            "checkpoint": "ckpt_000000100", "changed": {"n_step": [1, 3]}}) + "\n")
    p = collect(tmp_path / "runs", out, "0-1", config)
    assert p.returncode == 0, p.stderr
    d = json.loads(out.read_text())
    assert [r["forked_from"] for r in d["runs"]] == [
        None, {"run": "elsewhere/seed_1", "checkpoint": "ckpt_000000100", "episodes": 100, "changed": {"n_step": [1, 3]}}]
    assert "forked: coher seed 1 from seed_1 at 100 episodes" in p.stdout
    assert d["methods"]["coher"]["median"] == 500.0  # a fork counts like any run
