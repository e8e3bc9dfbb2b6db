"""`coher-kit analyze stages`: per-stage episodes of results files and of run directories."""

import json
from pathlib import Path

from tests.analysis.cli import run
from tests.sweep.fixtures import make_run


def results_file(path: Path, runs: list[dict], curriculum: str = "push.yaml", overrides: dict | None = None) -> Path:
    path.write_text(json.dumps({"benchmark": "bench_sample_efficiency", "curriculum": curriculum,
                                "config_overrides": overrides or {"n_step": 3}, "runs": runs}))
    return path


RUNS = [
    {"method": "coher", "seed": 0, "status": "passed", "episodes": 1000, "episodes_per_stage": [400, 100, 200, 300]},
    {"method": "coher", "seed": 1, "status": "passed", "episodes": 1800, "episodes_per_stage": [800, 300, 200, 500]},
    # stopped on stage 2 (the third), 250 episodes into it
    {"method": "coher", "seed": 2, "status": "running", "episodes": 1550, "episodes_per_stage": [1000, 300]},
    {"method": "her", "seed": 0, "status": "passed", "episodes": 5000, "episodes_per_stage": [5000]},
]


def stages(capsys, *args):
    return run(capsys, "analyze", "stages", *args)


def test_per_stage_statistics_keep_unfinished_runs_apart(tmp_path, capsys):
    src = results_file(tmp_path / "bench_sample_efficiency_n3.json", RUNS)
    out = tmp_path / "out" / "breakdown.json"
    code, stdout, err = stages(capsys, src, "--out", out)
    assert code == 0, err
    doc = json.loads(out.read_text())
    assert doc["paper_mean_episodes_per_stage"] == [5810.25, 2332.05, 3453.85, 9741.03]
    arm = doc["arms"]["n3"]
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
    lines = stdout.splitlines()
    assert lines[0] == "      paper (mean): 5,810 / 2,332 / 3,454 / 9,741"
    assert lines[1] == "                n3: median per stage (runs that passed it) 800 (3) / 300 (3) / 200 (2) +1 on it / 400 (2)"
    assert lines[2] == "stages: 1 arms; largest share of the mean total: n3 stage 0 47%"
    assert lines[3] == f"wrote {out}"


def test_run_directories_are_read_like_a_results_file(tmp_path, capsys):
    sweep = tmp_path / "sweep"
    make_run(sweep, "coher", 0, [400, 500, 700, 1000])
    make_run(sweep, "coher", 1, [800, 1100, 1300, 1800])
    make_run(sweep, "her", 0, [5000])  # on the last stage only: not an arm
    code, stdout, err = stages(capsys, sweep)
    assert code == 0, err
    assert "sweep: median per stage (runs that passed it) 600 (2) / 200 (2) / 200 (2) / 400 (2)" in stdout
    code, _, err = stages(capsys, sweep / "coher" / "seed_0")
    assert code == 0 and "seed_0: median per stage (runs that passed it) 400 (1) / 100 (1) / 200 (1) / 300 (1)" in _


def test_another_task_has_no_paper_means_and_its_own_stage_count(tmp_path, capsys):
    runs = [{"method": "coher", "seed": 0, "status": "passed", "episodes": 300, "episodes_per_stage": [100, 200]}]
    src = results_file(tmp_path / "bench_sample_efficiency_reach.json", runs, curriculum="reach_wall.yaml")
    out = tmp_path / "b.json"
    code, stdout, err = stages(capsys, src, "--out", out)
    assert code == 0, err
    arm = json.loads(out.read_text())["arms"]["reach"]
    assert arm["paper_mean_episodes_per_stage"] is None and [s["median"] for s in arm["stages"]] == [100.0, 200.0]
    assert "paper (mean)" not in stdout


def test_bad_input_is_one_line_naming_the_file_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "breakdown.json"
    out.write_text("earlier")
    bad = tmp_path / "bench_sample_efficiency_x.json"
    bad.write_text("{not json")
    code, stdout, err = stages(capsys, bad, "--out", out)
    assert (code, stdout) == (1, "")
    assert err.count("\n") == 1 and err.startswith(f"error: coher-kit analyze stages: {bad}: not a results file of bench_sample_efficiency.py")
    code, _, err = stages(capsys, tmp_path / "missing", "--out", out)
    assert (code, err) == (1, f"error: coher-kit analyze stages: {tmp_path / 'missing'}: no such file or directory\n")
    only_her = results_file(tmp_path / "bench_sample_efficiency_her.json", RUNS[3:])
    code, _, err = stages(capsys, only_her, "--out", out)
    assert code == 1 and "no runs through the stages" in err
    assert out.read_text() == "earlier"


def test_hgg_through_the_stages_is_an_arm_and_hgg_on_the_last_stage_is_not(tmp_path, capsys):
    hgg = [{**r, "method": "hgg"} for r in RUNS[:3]]
    staged = results_file(tmp_path / "bench_sample_efficiency_h.json", hgg, overrides={"stage_shifts": True})
    last_only = results_file(tmp_path / "bench_sample_efficiency_l.json", [{**RUNS[3], "method": "hgg"}])
    both = results_file(tmp_path / "bench_sample_efficiency_b.json", RUNS[:2] + hgg[:1], overrides={"stage_shifts": True})
    out = tmp_path / "breakdown.json"
    code, _, err = stages(capsys, staged, last_only, both, "--out", out)
    assert code == 0, err
    arms = json.loads(out.read_text())["arms"]
    assert sorted(arms) == ["b", "b hgg", "h"]
    assert (arms["h"]["method"], arms["h"]["runs"], arms["h"]["stages"][0]["median"]) == ("hgg", 3, 800.0)
    assert (arms["b"]["method"], arms["b"]["runs"], arms["b hgg"]["runs"]) == ("coher", 2, 1)
    code, _, err = stages(capsys, last_only, "--out", out)
    assert code == 1 and "no runs through the stages" in err
