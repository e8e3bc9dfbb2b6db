"""Arms against a baseline from per-seed records (`coher-kit results compare`)."""

import json
import math

import pytest
from scipy import stats
from typer.testing import CliRunner

from coher_kit.cli import app
from coher_kit.sweep.compare import ArmError, compare, holm, parse_arm
from tests.sweep.test_table1 import rec


def test_holm_steps_down_and_leaves_missing_tests_out_of_the_count():
    # sorted 0.01, 0.03, 0.04 of three tests: 3 x 0.01, 2 x 0.03, then max(0.06, 1 x 0.04)
    assert holm([0.01, 0.04, 0.03, None]) == pytest.approx([0.03, 0.06, 0.06, None])
    assert holm([0.5, 0.9]) == [1.0, 1.0]  # capped at 1
    assert holm([]) == []
    assert holm([float("nan"), 0.01, 0.03]) == pytest.approx([None, 0.02, 0.03])  # NaN: no test


def test_an_arm_is_a_cell_with_an_optional_label():
    assert parse_arm("H=push/fast/coher", "--baseline").label == "H"
    spec = parse_arm("push_final_add/fast/coher", "--arm")
    assert (spec.label, spec.task, spec.recipe, spec.method) == ("push_final_add/fast/coher", "push_final_add", "fast", "coher")
    for bad in ("push/fast", "=push/fast/coher", "push//coher", "push/fast/coher/x", "a|b=push/fast/coher"):
        with pytest.raises(ArmError, match=r"^--arm: '.*' is not an arm: write \[LABEL=\]TASK/RECIPE/METHOD"):
            parse_arm(bad, "--arm")


def records():
    out = [rec("coher", s, "passed", 1000 * (s - 9), recipe="fast", task="pnp") for s in range(10, 15)]  # 1,000-5,000
    out += [rec("coher", s, "passed", 100 * (s - 9), recipe="fast", task="pnp_add") for s in range(10, 15)]  # faster
    out += [rec("coher", s, "passed", 10000 * (s - 9), recipe="fast", task="pnp_grow") for s in range(10, 15)]  # slower
    # two solved, two at the cap, one still going (censored, left out of the rank-sum)
    out += [rec("coher", 10, "passed", 500, recipe="fast", task="pnp_auto"), rec("coher", 11, "passed", 800, recipe="fast", task="pnp_auto"),
            rec("coher", 12, "budget", 9000, recipe="fast", task="pnp_auto"), rec("coher", 13, "budget", 9000, recipe="fast", task="pnp_auto"),
            rec("coher", 14, "stopped", 300, recipe="fast", task="pnp_auto")]
    out += [rec("coher", 15, "passed", 10, recipe="fast", task="pnp")]  # outside the seeds compared
    return out


def test_arms_are_tested_one_sided_against_the_baseline_and_holm_adjusted():
    base = parse_arm("H=pnp/fast/coher", "--baseline")
    arms = [parse_arm(a, "--arm") for a in ("add=pnp_add/fast/coher", "grow=pnp_grow/fast/coher", "C=pnp_auto/fast/coher")]
    h, add, grow, auto = compare(records(), base, arms, seeds=list(range(10, 15)))
    assert (h.label, h.runs, h.solved, h.median_solved, h.seeds) == ("H", 5, 5, 3000.0, (10, 11, 12, 13, 14))
    assert h.rank_sum_p is None and h.log_rank_p is None
    assert add.median_solved == 300.0 and grow.median_solved == 30000.0
    assert add.rank_sum_p == pytest.approx(stats.ranksums([100, 200, 300, 400, 500], [1000, 2000, 3000, 4000, 5000],
                                                          alternative="less").pvalue)
    assert add.rank_sum_p < 0.01 < 0.5 < grow.rank_sum_p and add.log_rank_p < 0.05 < 0.5 < grow.log_rank_p
    # the continuous arm: 4 finished (the run still going is not ranked), the unsolved ranked last
    assert (auto.runs, auto.solved, auto.unfinished) == (4, 2, 1)
    assert auto.rank_sum_p == pytest.approx(stats.ranksums([500, 800, math.inf, math.inf], [1000, 2000, 3000, 4000, 5000],
                                                           alternative="less").pvalue)
    assert auto.episodes == ((10, "passed", 500), (11, "passed", 800), (12, "budget", 9000), (13, "budget", 9000),
                             (14, "stopped", 300))
    raw = [add.rank_sum_p, grow.rank_sum_p, auto.rank_sum_p]
    assert [r.rank_sum_p_holm for r in (add, grow, auto)] == pytest.approx(holm(raw))
    assert [r.log_rank_p_holm for r in (add, grow, auto)] == pytest.approx(holm([add.log_rank_p, grow.log_rank_p, auto.log_rank_p]))
    assert add.rank_sum_p_holm > add.rank_sum_p
    # without the seed filter the baseline's seed 15 counts
    assert compare(records(), base, arms[:1])[0].seeds == (10, 11, 12, 13, 14, 15)


def test_an_arm_whose_runs_all_stopped_before_any_solve_has_no_log_rank_and_leaves_the_others_alone():
    # scipy's log-rank is NaN when no run of a group is at risk at any solve time
    stopped = [rec("coher", s, "stopped", 500, recipe="fast", task="pnp_cut") for s in range(10, 15)]
    base = parse_arm("H=pnp/fast/coher", "--baseline")
    arms = [parse_arm(a, "--arm") for a in ("E=pnp_cut/fast/coher", "add=pnp_add/fast/coher")]
    h, cut, add = compare(records() + stopped, base, arms, seeds=list(range(10, 15)))
    assert cut.log_rank_p is None and cut.log_rank_p_holm is None and cut.runs == 0
    alone = compare(records(), base, arms[1:], seeds=list(range(10, 15)))[1]
    assert add.log_rank_p == alone.log_rank_p and add.log_rank_p_holm == pytest.approx(alone.log_rank_p)


def test_cells_the_records_lack_and_repeated_labels_are_refused():
    base = parse_arm("H=pnp/fast/coher", "--baseline")
    with pytest.raises(ArmError, match=r"^--arm pnp_ramp/fast/coher: no records of pnp_ramp/fast/coher \(the records "
                                       r"hold pnp/fast/coher, pnp_add/fast/coher"):
        compare(records(), base, [parse_arm("pnp_ramp/fast/coher", "--arm")])
    with pytest.raises(ArmError, match=r"^--baseline H: no records of pnp/fast/coher for the seeds asked"):
        compare(records(), base, [parse_arm("pnp_add/fast/coher", "--arm")], seeds=[99])
    with pytest.raises(ArmError, match="the label 'H' is given twice"):
        compare(records(), base, [parse_arm("H=pnp_add/fast/coher", "--arm")])


def test_the_compare_command(tmp_path):
    a, b = tmp_path / "table1.json", tmp_path / "gen.json"
    rs = records()
    a.write_text(json.dumps({"format": 1, "runs": [r for r in rs if r["task"] == "pnp"]}))
    b.write_text(json.dumps({"format": 1, "runs": [r for r in rs if r["task"] != "pnp"]}))
    runner = CliRunner()
    args = ["results", "compare", str(a), str(b), "--baseline", "H=pnp/fast/coher", "--arm", "add=pnp_add/fast/coher",
            "--arm", "C=pnp_auto/fast/coher", "--seeds", "10-14", "--out", str(tmp_path / "out"), "--name", "gen_pnp"]
    r = runner.invoke(app, args)
    assert r.exit_code == 0, r.output
    assert "| H | pnp/fast/coher | 5 | 5 | 0 | 3,000 |" in r.output and "| C | pnp_auto/fast/coher | 4 | 2 | 1 | 650 |" in r.output
    doc = json.loads((tmp_path / "out" / "gen_pnp.json").read_text())
    assert doc["baseline"] == "H" and doc["seeds"] == [10, 11, 12, 13, 14] and [x["label"] for x in doc["arms"]] == ["H", "add", "C"]
    assert (tmp_path / "out" / "gen_pnp.md").read_text() in r.output
    # bad values exit 2, an unreadable records file 1; nothing is written then
    for bad, code, msg in ((["--arm", "pnp_add/fast"], 2, "is not an arm"), (["--seeds", "14-10"], 2, "runs backwards"),
                           (["--arm", "pnp_ramp/fast/coher"], 2, "no records of pnp_ramp/fast/coher"),
                           (["--name", "../x"], 2, "not a file name"), (["--name", "x.md"], 2, "no .md or .json")):
        r = runner.invoke(app, [*args, *bad, "--out", str(tmp_path / "bad")])
        assert r.exit_code == code and msg in r.output and not (tmp_path / "bad").exists(), (bad, r.output)
    # a run in two files counts once: refused, naming both
    r = runner.invoke(app, [*args[:3], str(a), *args[3:], "--out", str(tmp_path / "bad")])
    assert r.exit_code == 1 and "the run pnp/fast/coher/10 is also in" in r.output and not (tmp_path / "bad").exists()
    (tmp_path / "file").write_text("")
    r = runner.invoke(app, [*args, "--out", str(tmp_path / "file")])
    assert r.exit_code == 1 and f"--out {tmp_path / 'file'}: cannot make the directory" in r.output
    assert "Traceback" not in r.output
    # caps that differ are said under the table
    rs2 = [dict(r, cap=100000 if r["task"] == "pnp" else 9000) for r in rs]
    b.write_text(json.dumps({"format": 1, "runs": [r for r in rs2 if r["task"] != "pnp"]}))
    a.write_text(json.dumps({"format": 1, "runs": [r for r in rs2 if r["task"] == "pnp"]}))
    r = runner.invoke(app, args)
    assert r.exit_code == 0 and "The arms' caps differ (H: 100,000; add: 9,000; C: 9,000)" in r.output, r.output
    b.write_text("[]")
    r = runner.invoke(app, [*args, "--out", str(tmp_path / "bad")])
    assert r.exit_code == 1 and "not a coher-kit records file" in r.output
    r = runner.invoke(app, ["results", "compare", str(tmp_path / "none.json"), "--baseline", "pnp/fast/coher", "--arm",
                            "pnp_add/fast/coher", "--out", str(tmp_path / "bad")])
    assert r.exit_code == 1 and "none.json: no such records file" in r.output
