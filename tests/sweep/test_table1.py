"""Result records that outlive run directories, and Table 1 from them (`coher-kit results`)."""

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from coher_kit.cli import app
from coher_kit.sweep.table1 import RecordsError, cells, coher_vs_her, collect, load_records, markdown, merge
from tests.sweep.fixtures import make_run


def rec(method, seed, status, episodes, recipe="paper", task="push"):
    return {"task": task, "recipe": recipe, "method": method, "seed": seed, "status": status, "episodes": episodes,
            "episodes_to_solve": episodes if status == "passed" else None, "shift_episodes": []}


def test_a_record_only_moves_forward():
    old = [rec("coher", 1, "stopped", 5000), rec("her", 1, "passed", 9000)]
    new = [rec("coher", 1, "stopped", 3000), rec("her", 1, "stopped", 100), rec("coher", 2, "passed", 700)]
    merged, changes = merge(old, new)
    # a shorter copy of an unfinished run and any copy of a finished one change nothing
    assert {(r["method"], r["seed"]): (r["status"], r["episodes"]) for r in merged} == {
        ("coher", 1): ("stopped", 5000), ("her", 1): ("passed", 9000), ("coher", 2): ("passed", 700)}
    assert changes == ["added push/paper/coher/2: passed at 700 episodes"]
    merged, changes = merge(merged, [rec("coher", 1, "budget", 80000)])
    assert [r["status"] for r in merged if (r["method"], r["seed"]) == ("coher", 1)] == ["budget"]
    assert changes == ["updated push/paper/coher/1: budget at 80,000 episodes"]


def test_collect_writes_records_of_run_directories(tmp_path):
    d = make_run(tmp_path / "sw", "coher", 0, [100, 200, 300, 400])
    (d / "config.yaml").write_text("cpu_linear: onednn\n")  # the kernels the probe chose
    (d / "machine.json").write_text(json.dumps({"cpu_model": "Some CPU", "torch_cpu_capability": "AVX512"}))
    make_run(tmp_path / "sw", "her", 0, None, episodes=900)
    into = tmp_path / "records.json"
    collect([tmp_path / "sw"], into, "paper", 900, "2026-12-24")
    got = {(r["method"], r["seed"]): r for r in load_records(into)}
    assert got["coher", 0]["status"] == "passed" and got["coher", 0]["episodes_to_solve"] == 400
    assert got["coher", 0]["shift_episodes"] == [100, 200, 300, 400]
    assert got["her", 0]["status"] == "budget" and got["her", 0]["cap"] == 900
    assert got["coher", 0]["curve"][-1] == [400, 0.95, 3]
    assert (got["coher", 0]["cpu_linear"], got["coher", 0]["cpu_capability"], got["coher", 0]["cpu"]) == (
        "onednn", "AVX512", "Some CPU")
    assert got["her", 0]["cpu_linear"] is None and got["her", 0]["cpu_capability"] is None  # not recorded
    with pytest.raises(RecordsError, match="recipe"):
        collect([tmp_path / "sw"], tmp_path / "other.json", None, None, "2026-12-24")
    into.write_text("{}")
    with pytest.raises(RecordsError, match="not a coher-kit records file"):
        load_records(into)
    into.write_text(json.dumps({"format": 1, "runs": [dict(rec("coher", 0, "passed", 400), episodes_to_solve=None)]}))
    with pytest.raises(RecordsError, match=r"runs\[0\] lacks episodes_to_solve \(it passed\)"):
        load_records(into)


def test_a_forks_record_names_the_code_and_host_that_trained_it(tmp_path):
    d = make_run(tmp_path / "sw", "coher", 0, [100, 200, 300, 400])
    (d / "versions.json").write_text(json.dumps({"git_revision": "a" * 40, "git_dirty": False}))  # its source's
    mine = {"git_revision": "b" * 40, "git_dirty": False}
    events = [{"event": "forked", "episodes": 200, "versions": {"git_revision": "c" * 40, "git_dirty": True}},
              {"event": "resumed", "episodes": 200, "versions": mine, "machine": {"cpu_model": "Some CPU"}}]
    (d / "events.jsonl").write_text("".join(json.dumps(e) + "\n" for e in events))
    into = tmp_path / "records.json"
    collect([tmp_path / "sw"], into, "fast-fork", None, "2026-12-24")
    (got,) = load_records(into)
    assert (got["git_revision"], got["git_dirty"], got["cpu"]) == ("b" * 40, False, "Some CPU")
    # a run that was not forked keeps its own setup files' revision through its resumes
    (d / "events.jsonl").write_text(json.dumps(events[1]) + "\n")
    other = tmp_path / "other.json"
    collect([tmp_path / "sw"], other, "fast", None, "2026-12-24")
    assert load_records(other)[0]["git_revision"] == "a" * 40


def test_cells_count_finished_and_unfinished_runs_and_pair_coher_with_her():
    records = [rec("coher", s, "passed", e) for s, e in ((0, 100), (1, 200), (2, 300))]
    records += [rec("her", 0, "passed", 500), rec("her", 1, "budget", 1000), rec("her", 2, "stopped", 400)]
    table = {c.method: c for c in cells(records)}
    assert (table["coher"].runs, table["coher"].solved, table["coher"].median_solved) == (3, 3, 200.0)
    assert table["coher"].paper_median == 20450
    # her: one solved, one at its cap, one unfinished: censored at 400, it leaves two at risk, so
    # S(500) = 1/2 and the KM median is 500, the solved run's count (not the 750 of 500 and 1,000)
    assert (table["her"].runs, table["her"].solved, table["her"].stopped, table["her"].km_median) == (2, 1, 1, 500.0)
    (pair,) = coher_vs_her(records)
    assert pair["rank_sum_p_a_less"] < 0.1 and pair["log_rank_p_a_faster"] < 0.05
    text = markdown(list(table.values()), [pair])
    assert "| push | paper | coher | 3 | 3 | 0 | 200 | 200 [100, ∞] | 20,450 | 0-2 |" in text


def test_the_results_commands(tmp_path):
    make_run(tmp_path / "sw", "coher", 3, [100, 200, 300, 400])
    into = tmp_path / "r.json"
    runner = CliRunner()
    r = runner.invoke(app, ["results", "collect", str(tmp_path / "sw"), "--recipe", "fast", "--into", str(into)])
    assert r.exit_code == 0 and "added push/fast/coher/3: passed at 400 episodes" in r.output
    r = runner.invoke(app, ["results", "table", str(into), "--out", str(tmp_path / "t")])
    assert r.exit_code == 0, r.output
    assert json.loads((tmp_path / "t" / "table1.json").read_text())["cells"][0]["km_median"] == 400.0
    assert (tmp_path / "t" / "fig_success_push.svg").read_text().startswith("<?xml")
    into.write_text("[]")
    r = runner.invoke(app, ["results", "table", str(into)])
    assert r.exit_code == 1 and "not a coher-kit records file" in r.output


def test_the_committed_records_load():
    records = load_records(Path(__file__).resolve().parents[2] / "docs" / "results" / "table1_runs.json")
    assert {(r["task"], r["recipe"], r["method"]) for r in records} >= {("push", "fast", "coher")}
