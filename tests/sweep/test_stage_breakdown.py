"""benchmarks/stage_breakdown.py: per-stage episodes of the arms of bench_sample_efficiency.py."""

import json
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "benchmarks" / "stage_breakdown.py"


def results_file(path: Path, runs: list[dict], curriculum: str = "push.yaml", overrides: dict | None = None) -> Path:
    path.write_text(json.dumps({"benchmark": "bench_sample_efficiency", "curriculum": curriculum,
                                "config_overrides": overrides or {"n_step": 3}, "runs": runs}))
    return path


def run(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), *map(str, args)], capture_output=True, text=True,
                          cwd=REPO, timeout=120)


RUNS = [
    {"method": "coher", "seed": 0, "status": "passed", "episodes": 1000, "episodes_per_stage": [400, 100, 200, 300]},
    {"method": "coher", "seed": 1, "status": "passed", "episodes": 1800, "episodes_per_stage": [800, 300, 200, 500]},
    # stopped on stage 2 (the third), 250 episodes into it
    {"method": "coher", "seed": 2, "status": "running", "episodes": 1550, "episodes_per_stage": [1000, 300]},
    {"method": "her", "seed": 0, "status": "passed", "episodes": 5000, "episodes_per_stage": [5000]},
]


def test_per_stage_statistics_keep_unfinished_runs_apart(tmp_path):
    src = results_file(tmp_path / "bench_sample_efficiency_n3.json", RUNS)
    out = tmp_path / "out" / "breakdown.json"
    p = run(src, "--out", out)
    assert p.returncode == 0, p.stderr
    arm = json.loads(out.read_text())["arms"]["n3"]
    assert (arm["runs"], arm["passed"], arm["seeds"]) == (3, 2, [0, 1, 2])  # HER's run is not COHER's
    s0, s1, s2, s3 = arm["stages"]
    assert (s0["passed"], s0["median"], s0["mean"], s0["min"], s0["max"]) == (3, 800.0, 733.3, 400, 1000)
    assert (s1["median"], s1["unfinished"]) == (300.0, [])
    # seed 2's 250 episodes on stage 2 are a lower bound: listed, not averaged in
    assert (s2["passed"], s2["mean"], s2["unfinished"]) == (2, 200.0, [{"seed": 2, "episodes_so_far": 250}])
    assert (s3["passed"], s3["mean"], s3["sd"]) == (2, 400.0, 141.4)
    total = 733.3 + 233.3 + 200.0 + 400.0
    assert abs(s0["share_of_mean_total"] - round(733.3 / total, 3)) < 1e-9
    assert abs(sum(s["share_of_mean_total"] for s in arm["stages"]) - 1) < 0.005
    assert (arm["total_of_passed_runs"]["passed"], arm["total_of_passed_runs"]["median"]) == (2, 1400.0)
    assert "n3: median per stage" in p.stdout and "+1 on it" in p.stdout
    assert p.stdout.strip().splitlines()[-1].startswith("stage_breakdown: 1 arms;")


def test_bad_input_is_one_line_naming_the_file_and_writes_nothing(tmp_path):
    out = tmp_path / "breakdown.json"
    out.write_text("earlier")
    bad = tmp_path / "bench_sample_efficiency_x.json"
    bad.write_text("{not json")
    p = run(bad, "--out", out)
    assert p.returncode != 0
    assert p.stderr.strip().count("\n") == 0 and str(bad) in p.stderr
    other = results_file(tmp_path / "bench_sample_efficiency_pp.json", RUNS, curriculum="pick_and_place.yaml")
    p = run(other, "--out", out)
    assert p.returncode != 0 and "pick_and_place.yaml" in p.stderr
    only_her = results_file(tmp_path / "bench_sample_efficiency_her.json", RUNS[3:])
    p = run(only_her, "--out", out)
    assert p.returncode != 0 and "no runs through the stages" in p.stderr
    assert out.read_text() == "earlier"


def test_hgg_through_the_stages_is_an_arm_and_hgg_on_the_last_stage_is_not(tmp_path):
    hgg = [{**r, "method": "hgg"} for r in RUNS[:3]]
    staged = results_file(tmp_path / "bench_sample_efficiency_h.json", hgg, overrides={"stage_shifts": True})
    last_only = results_file(tmp_path / "bench_sample_efficiency_l.json", [{**RUNS[3], "method": "hgg"}])
    both = results_file(tmp_path / "bench_sample_efficiency_b.json", RUNS[:2] + hgg[:1], overrides={"stage_shifts": True})
    out = tmp_path / "breakdown.json"
    p = run(staged, last_only, both, "--out", out)
    assert p.returncode == 0, p.stderr
    arms = json.loads(out.read_text())["arms"]
    assert sorted(arms) == ["b", "b hgg", "h"]
    assert (arms["h"]["method"], arms["h"]["runs"], arms["h"]["stages"][0]["median"]) == ("hgg", 3, 800.0)
    assert (arms["b"]["method"], arms["b"]["runs"], arms["b hgg"]["runs"]) == ("coher", 2, 1)
    p = run(last_only, "--out", out)
    assert p.returncode != 0 and "no runs through the stages" in p.stderr
