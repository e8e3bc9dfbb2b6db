"""Kaplan-Meier medians and the log-rank test for runs censored at their cap or at a stop."""

from pathlib import Path

import pytest

from coher_kit.sweep.runs import RunRecord
from coher_kit.sweep.stats import kaplan_meier, log_rank


def runs(solved=(), stopped=(), method="coher"):
    out = [RunRecord(Path(f"s{i}"), "push", method, i, "passed", e, e, (e,), ()) for i, e in enumerate(solved)]
    out += [RunRecord(Path(f"u{i}"), "push", method, 100 + i, "budget", e, None, (), ()) for i, e in enumerate(stopped)]
    return out


def test_kaplan_meier_median_by_hand():
    # solved at 5, 8, 12; censored at 10 and 20. S(5) = 4/5, S(8) = 4/5 * 3/4 = 0.6, the run censored
    # at 10 leaves two at risk, S(12) = 0.6 * 1/2 = 0.3: the median is 12 (the solved-only median, 8,
    # would ignore that two runs needed more than 10 and 20)
    km = kaplan_meier(runs(solved=(5, 8, 12), stopped=(10, 20)))
    assert (km.runs, km.solved, km.median) == (5, 3, 12.0)
    assert km.solved_share == pytest.approx(0.6)
    # the band's lower curve is at 0.20 already at 5; the upper one stays above 0.5 (0.72 at 12)
    assert km.ci_low == 5.0 and km.ci_high is None


def test_kaplan_meier_without_censoring_is_the_ordinary_median_of_an_odd_count():
    km = kaplan_meier(runs(solved=(300, 100, 200)))
    # three runs cannot bound the median from above: the log-log band is undefined where the
    # estimate reaches 0 (R's survfit gives NA there too)
    assert (km.median, km.ci_low, km.ci_high) == (200.0, 100.0, None)


def test_censored_runs_shift_the_median_up():
    # censored at 50 (before any solve: it leaves the risk set) and 400: S(100) = 2/3, S(200) = 1/3
    assert kaplan_meier(runs(solved=(100, 200), stopped=(50, 400))).median == 200.0
    # fewer than half solved before the last censoring: no median
    assert kaplan_meier(runs(solved=(100,), stopped=(400, 400))).median is None
    assert kaplan_meier(runs(stopped=(400,))).median is None


def test_log_rank_says_which_group_solves_faster():
    fast = runs(solved=(100, 120, 140, 160, 180), method="coher")
    slow = runs(solved=(300,), stopped=(1000, 1000, 1000, 1000), method="her")
    t = log_rank(fast, slow, "coher", "her")
    assert t.p_a_faster < 0.01 and t.p_two_sided < 0.02
    back = log_rank(slow, fast, "her", "coher")
    assert back.p_a_faster > 0.99
    assert back.p_two_sided == pytest.approx(t.p_two_sided)
    assert log_rank(runs(stopped=(5,)), runs(stopped=(6,)), "a", "b") is None
