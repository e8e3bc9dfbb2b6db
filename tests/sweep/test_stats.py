"""Table 1 statistics on hand-made run records: per-method numbers, the median over every run, the
rank-sum test, episodes per stage and the settings that differ between a method's runs."""

import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats as sps

from coher_kit.sweep.runs import RunRecord
from coher_kit.sweep.stats import (
    describe_setting_values,
    median_all_text,
    method_stats,
    rank_sum,
    setting_differences,
    stage_means,
)


def run(method, seed, solved_at=None, played=None, shifts=(), config=None, learners=None, collectors=()):
    """A finished run (solved_at) or one stopped unsolved after `played` episodes."""
    episodes = solved_at if solved_at is not None else played
    status = "passed" if solved_at is not None else "budget"
    return RunRecord(Path(f"{method}-{seed}"), "push", method, seed, status, episodes, solved_at,
                     tuple(shifts), (), config=config, learners=learners, collectors=collectors)


def test_method_stats_by_hand():
    runs = [run("coher", 0, 400), run("coher", 1, 300), run("coher", 2, 500), run("coher", 3, played=900),
            run("her", 0, 100)]  # another method's run never counts
    s = method_stats(runs, "coher")
    assert (s.method, s.runs, s.solved) == ("coher", 4, 3)
    assert s.mean == pytest.approx(400.0) and s.median == 400.0
    assert s.std == pytest.approx(100.0)  # sample std (ddof 1) of 300, 400, 500; ddof 0 gives 81.6
    assert (s.min, s.max) == (300, 500) and isinstance(s.min, int)
    assert s.unsolved_seeds == (3,)
    # over all four, the unsolved one counted as its 900 played: median of 300, 400, 500, 900 =
    # 450; counted as never solving it is the median of 300, 400, 500, inf = 450 too: exact
    assert (s.median_all, s.median_all_exact) == (450.0, True)


def test_the_median_over_every_run_is_a_lower_bound_when_an_unsolved_run_decides_it():
    runs = [run("her", 0, 100), run("her", 1, played=200), run("her", 2, played=300)]
    s = method_stats(runs, "her")
    # 100, 200, 300 -> 200; with the unsolved as never solving: 100, inf, inf -> inf
    assert (s.median_all, s.median_all_exact) == (200.0, False)
    assert median_all_text(s.median_all, s.median_all_exact) == ">= 200.0"
    assert median_all_text(7, True, fmt=lambda v: f"{v:,}") == "7"
    assert median_all_text(1234, False, fmt=lambda v: f"{v:,}", ge="≥") == "≥1,234"


def test_one_solved_run_has_no_spread_and_none_solved_has_no_numbers():
    one = method_stats([run("cher", 0, 700)], "cher")
    assert (one.mean, one.median, one.std, one.min, one.max) == (700.0, 700.0, None, 700, 700)
    none = method_stats([run("hgg", 0, played=20_000), run("hgg", 1, played=20_000)], "hgg")
    assert (none.runs, none.solved, none.mean, none.median, none.std, none.min, none.max) == (2, 0, None, None, None,
                                                                                              None, None)
    assert none.unsolved_seeds == (0, 1)
    assert (none.median_all, none.median_all_exact) == (20_000.0, False)
    empty = method_stats([], "her")
    assert (empty.runs, empty.median_all, empty.median_all_exact) == (0, None, True)


def test_rank_sum_matches_scipy_with_and_without_the_unsolved_runs():
    runs = [run("coher", s, e) for s, e in enumerate((400, 300, 500))]
    runs += [run("her", 0, 600), run("her", 1, 450), run("her", 2, played=900)]
    only = rank_sum(runs, "coher", "her", censored=False)
    assert (only.a, only.b, only.censored) == ("coher", "her", False)
    want = sps.ranksums([400, 300, 500], [600, 450])
    assert only.statistic == pytest.approx(want.statistic) and only.p_two_sided == pytest.approx(want.pvalue)
    assert only.p_a_less == pytest.approx(sps.ranksums([400, 300, 500], [600, 450], alternative="less").pvalue)
    cens = rank_sum(runs, "coher", "her", censored=True)
    xs, ys = [400, 300, 500], [600, 450, math.inf]
    assert cens.censored is True
    assert cens.statistic == pytest.approx(sps.ranksums(xs, ys).statistic)
    assert cens.p_two_sided == pytest.approx(sps.ranksums(xs, ys).pvalue)
    assert cens.p_a_less == pytest.approx(sps.ranksums(xs, ys, alternative="less").pvalue)
    assert cens.p_a_less < only.p_a_less  # the unsolved HER run makes COHER's lead clearer
    # a method with no (solved) runs gives no test
    assert rank_sum(runs, "coher", "cher", censored=True) is None
    assert rank_sum([run("coher", 0, 1), run("her", 0, played=9)], "coher", "her", censored=False) is None
    assert rank_sum([run("coher", 0, 1), run("her", 0, played=9)], "her", "coher", censored=False) is None


def test_stage_means_average_each_stage_over_the_runs_that_passed_it():
    runs = [run("coher", 0, 1000, shifts=(100, 400, 1000)), run("coher", 1, 700, shifts=(300, 700)),
            run("coher", 2, played=50, shifts=()), run("her", 0, 5, shifts=(5,))]
    # stage 0: 100 and 300 -> 200; stage 1: 300 and 400 -> 350; stage 2: 600 (one run)
    assert stage_means(runs) == [200.0, 350.0, 600.0]
    assert stage_means(runs, "her") == [5.0]
    assert stage_means(runs, "cher") == []


def test_setting_differences_name_the_key_the_values_and_their_seeds():
    a = {"method": "coher", "seed": 0, "n_step": 3, "collector": "thread"}
    b = {"method": "coher", "seed": 1, "n_step": 1, "collector": "process"}
    c = {"method": "coher", "seed": 2, "n_step": 3}
    runs = [run("coher", 0, 10, config=a), run("coher", 1, 10, config=b), run("coher", 2, 10, config=c),
            run("coher", 3, 10, config=None),  # no config.yaml: skipped
            run("her", 0, 10, config={"method": "her", "seed": 0}), run("her", 1, 10, config={"method": "her", "seed": 1})]
    diff = setting_differences(runs)
    # the seed and collector (it never changes a CPU run's numbers) are not differences; a key an
    # older run lacks counts as its default (n_step 1)
    assert diff == {"coher": {"n_step": {"1": [1], "3": [0, 2]}}}
    assert describe_setting_values(diff["coher"]["n_step"]) == "1 (seeds 1); 3 (seeds 0, 2)"


def test_setting_differences_compare_the_learner_and_on_a_gpu_the_collector():
    cfg = {"method": "coher", "device": "auto"}
    cpu = run("coher", 0, 10, config={**cfg, "seed": 0}, learners=("cpu (AVX2)",), collectors=("thread",))
    gpu = run("coher", 1, 10, config={**cfg, "seed": 1, "device": "cuda"}, learners=("cuda:0 (H100)",),
              collectors=("process",))
    old = run("coher", 2, 10, config={**cfg, "seed": 2}, learners=None, collectors=("thread",))
    diff = setting_differences([cpu, gpu, old])
    # device is replaced by where the run learned; the run that does not record it is left out of that
    assert diff["coher"]["learner"] == {'"cpu (AVX2)"': [0], '"cuda:0 (H100)"': [1]}
    assert "device" not in diff["coher"]
    # the collector only counts for the GPU run; CPU runs do not have the key at all
    assert "collector" not in diff["coher"]
    two_gpu = run("coher", 3, 10, config={**cfg, "seed": 3}, learners=("cuda:0 (H100)",),
                  collectors=("thread", "process"))
    diff = setting_differences([gpu, two_gpu])
    assert diff["coher"]["collector"] == {'"process"': [1], '"thread, process"': [3]}
    assert "learner" not in diff["coher"]  # both learned on the same GPU



def test_two_solved_runs_have_a_spread_and_the_median_counts_episodes_to_solve_not_played():
    # a run may have played on past its pass (episodes 1,300, solved at 1,000): the numbers use 1,000
    runs = [RunRecord(Path("a"), "push", "coher", 0, "passed", 1300, 1000, (1000,), ()), run("coher", 1, 600)]
    s = method_stats(runs, "coher")
    assert s.std == pytest.approx(np.std([1000, 600], ddof=1))
    assert (s.median, s.median_all, s.median_all_exact, s.max) == (800.0, 800.0, True, 1000)


def test_setting_differences_join_the_learners_of_every_session():
    cfg = {"method": "coher", "device": "auto"}
    moved = run("coher", 0, 10, config={**cfg, "seed": 0}, learners=("cpu", "cuda:0"))
    stayed = run("coher", 1, 10, config={**cfg, "seed": 1}, learners=("cpu",))
    assert setting_differences([moved, stayed])["coher"]["learner"] == {'"cpu"': [1], '"cpu, cuda:0"': [0]}
