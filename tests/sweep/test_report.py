"""The report on run directories with known numbers: statistics checked against numpy/scipy."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from scipy import stats
from typer.testing import CliRunner

from coher_kit.cli import app
from coher_kit.sweep.report import build_report
from coher_kit.sweep.runs import RunReadError, find_runs
from tests.sweep.fixtures import make_run

COHER = {0: [100, 150, 250, 400], 1: [50, 100, 200, 300], 2: [200, 300, 350, 500]}
HER = {0: [600], 1: [450], 2: None}  # seed 2 never solved (budget 1000)


@pytest.fixture()
def runs_root(tmp_path):
    root = tmp_path / "sweep"
    for s, sh in COHER.items():
        make_run(root, "coher", s, sh)
    for s, sh in HER.items():
        make_run(root, "her", s, sh, episodes=1000)
    return root


def test_statistics_match_numpy_and_scipy(runs_root, tmp_path):
    doc = build_report([runs_root], tmp_path / "out")
    table = {row["method"]: row for row in doc["table1"]}
    coher = [400, 300, 500]
    assert table["coher"]["solved"] == 3 and table["coher"]["runs"] == 3
    assert table["coher"]["mean"] == pytest.approx(np.mean(coher))
    assert table["coher"]["median"] == pytest.approx(np.median(coher))
    assert table["coher"]["std"] == pytest.approx(np.std(coher, ddof=1))
    assert table["her"]["solved"] == 2 and tuple(table["her"]["unsolved_seeds"]) == (2,)
    assert table["her"]["mean"] == pytest.approx(525.0)
    tests = {(t["a"], t["b"], t["censored"]): t for t in doc["rank_sum"]}
    solved_only = tests[("coher", "her", False)]
    assert solved_only["p_two_sided"] == pytest.approx(stats.ranksums(coher, [600, 450]).pvalue)
    censored = tests[("coher", "her", True)]
    assert censored["p_a_less"] == pytest.approx(stats.ranksums(coher, [600, 450, np.inf], alternative="less").pvalue)
    # episodes per stage of coher: differences of the shift points, averaged over seeds
    per_stage = np.mean([np.diff([0] + sh) for sh in COHER.values()], axis=0)
    assert doc["episodes_per_stage_mean"]["coher"] == pytest.approx(per_stage.tolist())
    assert doc["paper"]["push"]["coher"]["median"] == 20450


def test_artefacts_exist_and_are_not_empty(runs_root, tmp_path):
    out = tmp_path / "out"
    build_report([runs_root], out)
    for stem in ("fig_success", "fig_episodes", "fig_stages"):
        png = (out / f"{stem}.png").read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5000
        root = ET.parse(out / f"{stem}.svg").getroot()
        assert root.tag.endswith("svg") and len(list(root.iter())) > 50
    md = (out / "report.md").read_text()
    assert "| her | 3 | 2 |" in md and "unsolved" in md and "20,450" in md
    assert "<table>" in (out / "report.html").read_text()
    assert json.loads((out / "stats.json").read_text())["tasks"] == ["push"]
    assert (out / "table1.csv").read_text().splitlines()[2].startswith("her,3,2,525.00,525.0,")


def test_report_command_and_bad_input(runs_root, tmp_path):
    runner = CliRunner()
    result = runner.invoke(app, ["report", str(runs_root), "--out", str(tmp_path / "o")])
    assert result.exit_code == 0, result.output
    assert "report.md" in result.output
    empty = tmp_path / "empty"
    empty.mkdir()
    result = runner.invoke(app, ["report", str(empty), "--out", str(tmp_path / "o2")])
    assert result.exit_code == 1 and f"{empty}: holds no coher-kit run" in result.output
    with pytest.raises(RunReadError, match="no such directory"):
        find_runs([tmp_path / "missing"])
    (tmp_path / "o3").write_text("mine")
    result = runner.invoke(app, ["report", str(runs_root), "--out", str(tmp_path / "o3")])
    assert result.exit_code == 1 and f"--out {tmp_path / 'o3'}: is a file, not a report directory" in result.output
    assert (tmp_path / "o3").read_text() == "mine"


@pytest.mark.parametrize("name, text, message", [
    ("summary.json", '{"episodes": 5}', "summary.json: not a run summary (bad or missing 'result')"),
    ("summary.json", '[1, 2]', "summary.json: not a JSON object"),
    ("run.json", '{"task": "push", "method": "coher"}', "run.json: not a run record (bad or missing 'seed')"),
])
def test_a_run_file_with_missing_fields_is_one_line(runs_root, tmp_path, name, text, message):
    run = runs_root / "coher" / "seed_0"
    (run / name).write_text(text)
    result = CliRunner().invoke(app, ["report", str(runs_root), "--out", str(tmp_path / "o")])
    assert result.exit_code == 1 and isinstance(result.exception, SystemExit), result.output
    assert message in result.output and len(result.output.strip().splitlines()) == 1, result.output


def test_a_torn_last_metrics_row_is_dropped_and_a_short_row_is_named(runs_root, tmp_path):
    metrics = runs_root / "coher" / "seed_0" / "metrics.csv"
    rows = metrics.read_text()
    metrics.write_text(rows + "1000,50000,3")  # a kill in mid-append: no newline
    assert len(build_report([runs_root], tmp_path / "a")["table1"]) == 2
    metrics.write_text(rows + "1000,50000,3\n")  # a whole row with fields missing
    with pytest.raises(RunReadError, match="metrics.csv: malformed row"):
        build_report([runs_root], tmp_path / "b")


def test_copies_in_dot_directories_of_a_sweep_are_not_runs(runs_root):
    # what a gather of Ray results stopped half-way leaves beside the runs
    make_run(runs_root / ".gather-x1" / "old", "coher", 0, [10, 20, 30, 40])
    make_run(runs_root / "coher" / ".gather-x2", "coher", 1, [10, 20, 30, 40])
    runs = find_runs([runs_root])
    assert sorted((r.method, r.seed) for r in runs) == [("coher", 0), ("coher", 1), ("coher", 2),
                                                        ("her", 0), ("her", 1), ("her", 2)]
    assert not any(part.startswith(".") for r in runs for part in r.path.relative_to(runs_root).parts)


def test_an_unfinished_run_reports_the_shifts_it_made_so_far(tmp_path):
    d = make_run(tmp_path, "coher", 7, [400, 900, 1500, 2600])
    (d / "summary.json").unlink()  # still training (or killed): no summary yet
    (d / "events.jsonl").write_text('{"event": "shift", "episodes": 400, "from_stage": 0, "to_stage": 1}\n'
                                    '{"event": "shift", "episodes": 900, "from_stage": 1, "to_stage": 2}\n')
    (r,) = find_runs([tmp_path])
    assert r.status == "running" and not r.solved
    assert r.shift_episodes == (400, 900) and r.episodes_per_stage() == [400, 500]
    (d / "events.jsonl").write_text("{not json\n")
    with pytest.raises(RunReadError, match=r"events.jsonl:1: not a JSON line"):
        find_runs([tmp_path])


def test_a_run_record_carries_its_config_with_the_changes_of_every_resume(tmp_path):
    d = make_run(tmp_path, "coher", 3, [400, 900, 1500, 2600])
    assert find_runs([tmp_path])[0].config is None  # no config.yaml: nothing to tell
    (d / "config.yaml").write_text("seed: 3\nnum_envs: 2\ntest_envs: null\nbatch_size: 256\n")
    (d / "events.jsonl").write_text(
        '{"event": "shift", "episodes": 400, "from_stage": 0, "to_stage": 1}\n'
        '{"event": "resumed", "episodes": 500, "changed": {"num_envs": [2, 1]}, "versions": {}}\n'
        '{"event": "resumed", "episodes": 800, "changed": {"test_envs": [null, 10]}, "versions": {}}\n')
    (r,) = find_runs([tmp_path])
    assert r.config == {"seed": 3, "num_envs": 1, "test_envs": 10, "batch_size": 256}
    (d / "config.yaml").write_text("seed: [3\n")
    with pytest.raises(RunReadError, match=r"config.yaml: unreadable"):
        find_runs([tmp_path])


def test_the_report_flags_runs_of_one_method_trained_with_different_settings(tmp_path):
    runs_root = tmp_path / "runs"
    for seed in (0, 1, 2):
        make_run(runs_root, "coher", seed, [400, 900, 1500, 2600])
    make_run(runs_root, "her", 0, [3000], stages=4)
    cfg = "seed: {s}\nnum_envs: {n}\nparallel_grads: {p}\n"
    for seed, n, par in ((0, 2, "true"), (1, 1, "false"), (2, 1, "true")):
        (runs_root / "coher" / f"seed_{seed}" / "config.yaml").write_text(cfg.format(s=seed, n=n, p=par))
    (runs_root / "her" / "seed_0" / "config.yaml").write_text(cfg.format(s=0, n=2, p="true"))
    # seed 2 was resumed with num_envs 2: the record's config has it
    (runs_root / "coher" / "seed_2" / "events.jsonl").write_text(
        '{"event": "resumed", "episodes": 100, "changed": {"num_envs": [1, 2]}, "versions": {}}\n')
    doc = build_report([runs_root], tmp_path / "out")
    # parallel_grads gives the same numbers either way, the seed differs by design: neither is flagged
    assert doc["setting_differences"] == {"coher": {"num_envs": {"1": [1], "2": [0, 2]}}}
    md = (tmp_path / "out" / "report.md").read_text()
    assert "**Warning: the coher runs were not all trained with the same settings:**" in md
    assert "- `num_envs`: 1 (seeds 1); 2 (seeds 0, 2)" in md
    from typer.testing import CliRunner

    from coher_kit.cli import app

    r = CliRunner().invoke(app, ["report", str(runs_root), "--out", str(tmp_path / "out_cli")])
    assert r.exit_code == 0, r.output  # the warning on the console too, not only in the files
    # the same text as the Markdown's line: values "; ", settings " | " (a value may hold ", ")
    assert ("warning: the coher runs were not all trained with the same settings: num_envs: 1 (seeds 1); "
            "2 (seeds 0, 2)\n") in r.stderr
    (runs_root / "coher" / "seed_1" / "config.yaml").write_text(cfg.format(s=1, n=2, p="false"))
    assert build_report([runs_root], tmp_path / "out2")["setting_differences"] == {}
    assert "not all trained with the same settings" not in (tmp_path / "out2" / "report.md").read_text()


def test_the_report_compares_the_learner_each_session_ran_on(tmp_path):
    """`device: auto` is the same text on a CPU and on a GPU, and AVX2 and AVX-512 products differ in
    their last bits: the learner of machine.json and of each resume is compared, and on a GPU the
    collector too (there the thread and the process collector act on different devices)."""
    runs_root = tmp_path / "runs"
    cpu2 = {"learner_device": "cpu", "torch_cpu_capability": "AVX2"}
    cpu512 = {"learner_device": "cpu", "torch_cpu_capability": "AVX512"}
    gpu = {"learner_device": "cuda:0", "gpu": "NVIDIA H100", "torch_cpu_capability": "AVX512"}
    h100 = '"cuda (NVIDIA H100; CPU AVX512)"'  # the process collector acts on the host's CPU
    for seed, machine, collector, device in ((0, cpu2, "thread", "auto"), (1, cpu2, "process", "cpu"),
                                             (2, cpu2, "thread", "auto")):
        d = make_run(runs_root, "coher", seed, [400, 900, 1500, 2600])
        (d / "machine.json").write_text(json.dumps(machine))
        (d / "config.yaml").write_text(f"seed: {seed}\ncollector: {collector}\ndevice: {device}\n")
    old = make_run(runs_root, "coher", 3, [400, 900, 1500, 2600])  # from before machine.json: not compared
    (old / "config.yaml").write_text("seed: 3\n")
    # CPU learners with the same capability: the collector gives the same numbers, and `device: cpu`
    # is where `auto` ran: nothing flagged
    assert build_report([runs_root], tmp_path / "o1")["setting_differences"] == {}

    # seed 2 resumed on an AVX-512 host
    (runs_root / "coher" / "seed_2" / "events.jsonl").write_text(json.dumps(
        {"event": "resumed", "episodes": 100, "changed": {}, "versions": {}, "machine": cpu512}) + "\n")
    assert build_report([runs_root], tmp_path / "o2")["setting_differences"] == {
        "coher": {"learner": {'"cpu (AVX2)"': [0, 1], '"cpu (AVX2), cpu (AVX512)"': [2]}}}

    # seeds 0 and 1 learned on a GPU: now their collectors differ too
    for seed in (0, 1):
        (runs_root / "coher" / f"seed_{seed}" / "machine.json").write_text(json.dumps(gpu))
    diff = build_report([runs_root], tmp_path / "o3")["setting_differences"]["coher"]
    assert diff["collector"] == {'"process"': [1], '"thread"': [0]}  # CPU-learner seed 2 not compared
    assert diff["learner"] == {'"cpu (AVX2), cpu (AVX512)"': [2], h100: [0, 1]}
    md = (tmp_path / "o3" / "report.md").read_text()
    assert f'- `learner`: "cpu (AVX2), cpu (AVX512)" (seeds 2); {h100} (seeds 0, 1)' in md
    r = CliRunner().invoke(app, ["report", str(runs_root), "--out", str(tmp_path / "o4")])
    assert r.exit_code == 0, r.output  # two settings on one console line, values "; ", settings " | "
    assert (f'settings: collector: "process" (seeds 1); "thread" (seeds 0) | learner: "cpu (AVX2), cpu (AVX512)" '
            f'(seeds 2); {h100} (seeds 0, 1)\n') in r.stderr

    # a session whose record does not say (machine.json from before learner_device) is "unknown"
    (runs_root / "coher" / "seed_0" / "machine.json").write_text(json.dumps({"torch_cpu_capability": "AVX2"}))
    (runs_root / "coher" / "seed_0" / "events.jsonl").write_text(json.dumps(
        {"event": "resumed", "episodes": 100, "changed": {}, "versions": {}, "machine": gpu}) + "\n")
    diff = build_report([runs_root], tmp_path / "o5")["setting_differences"]["coher"]
    assert diff["learner"] == {'"cpu (AVX2), cpu (AVX512)"': [2], h100: [1], f'"unknown, {h100[1:]}': [0]}

    # seed 1 resumed with the thread collector: both end on it, but seed 1's first session was the process's
    (runs_root / "coher" / "seed_1" / "events.jsonl").write_text(json.dumps(
        {"event": "resumed", "episodes": 100, "changed": {"collector": ["process", "thread"]}, "versions": {},
         "machine": gpu}) + "\n")
    diff = build_report([runs_root], tmp_path / "o6")["setting_differences"]["coher"]
    assert diff["collector"] == {'"process, thread"': [1], '"thread"': [0]}


@pytest.mark.parametrize("name, text, why", [
    ("machine.json", "[]", "machine.json: not a JSON object"),
    ("machine.json", "{not json", "machine.json: unreadable"),
    ("events.jsonl", "3\n", "events.jsonl:1: not a JSON object"),
])
def test_a_damaged_run_record_is_one_line_naming_the_file(tmp_path, name, text, why):
    d = make_run(tmp_path / "runs", "coher", 0, [400, 900, 1500, 2600])
    (d / name).write_text(text)
    with pytest.raises(RunReadError, match=why):
        find_runs([tmp_path / "runs"])
    r = CliRunner().invoke(app, ["report", str(tmp_path / "runs"), "--out", str(tmp_path / "out")])
    assert r.exit_code == 1 and isinstance(r.exception, SystemExit), r.output  # not an uncaught error
    assert why in r.stderr and "Traceback" not in r.output


def _record(seed: int, solve: int | None, played: int):
    from coher_kit.sweep.runs import RunRecord

    return RunRecord(path=None, task="push", method="coher", seed=seed, status="passed" if solve else "running",
                     episodes=solve or played, episodes_to_solve=solve, shift_episodes=(), curve=())


def test_median_of_all_runs_counts_unfinished_runs_as_lower_bounds():
    from coher_kit.sweep.stats import method_stats

    # the slow runs are still going: the solved runs' median (9,600) is biased low
    runs = [_record(0, 11150, 0), _record(1, 9600, 0), _record(2, 8750, 0), _record(3, None, 11000),
            _record(4, None, 12300)]
    s = method_stats(runs, "coher")
    assert s.median == 9600.0 and s.solved == 3
    assert s.median_all == 11000.0 and s.median_all_exact is False  # at least 11,000: seed 3 may need more
    # an unfinished run already past the middle no longer changes the median
    runs[3] = _record(3, 11950, 0)
    s = method_stats(runs, "coher")
    assert s.median_all == 11150.0 and s.median_all_exact is True and s.median == 10375.0
    # every run solved: the two medians agree
    s = method_stats(runs[:4], "coher")
    assert s.median_all == s.median == np.median([11150, 9600, 8750, 11950]) and s.median_all_exact


def test_report_shows_the_median_of_all_runs(runs_root, tmp_path):
    out = tmp_path / "out"
    doc = build_report([runs_root], out)
    her = {row["method"]: row for row in doc["table1"]}["her"]
    # seed 2 stopped at its budget of 1,000 episodes: above both solved runs, so the median is exact
    assert her["median"] == 525.0 and her["median_all"] == 600.0 and her["median_all_exact"] is True
    assert "| 450 | 600 | 2 | 600 |" in (out / "report.md").read_text()
    assert (out / "table1.csv").read_text().splitlines()[0].endswith(",median_all_runs,median_all_runs_exact")
