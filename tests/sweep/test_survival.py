"""Kaplan-Meier medians and the log-rank test for runs censored at their cap or at a stop."""

from pathlib import Path

import numpy as np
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


def test_an_even_count_reaches_one_half_exactly_at_its_lower_middle():
    # S(200) = 2/4 = 0.5 exactly: the median is 200 (the first time S <= 0.5), not 300
    assert kaplan_meier(runs(solved=(400, 100, 300, 200))).median == 200.0


def test_no_solved_run_keeps_the_counts():
    km = kaplan_meier(runs(stopped=(400, 500)))
    assert (km.runs, km.solved, km.median, km.ci_low, km.ci_high) == (2, 0, None, None, None)
    assert km.solved_share == 0.0


@pytest.mark.filterwarnings("error")  # the band is undefined where S is 0 or 1: no warning escapes
def test_the_interval_is_the_log_log_band_by_hand():
    # 10 runs solved at 100, 200, ..., 1000, none censored. Greenwood: Var(log S(t)) =
    # sum d / (n (n - d)); the log-log band is S^exp(+-z sqrt(Var) / |log S|)
    times = np.arange(100, 1001, 100)
    km = kaplan_meier(runs(solved=tuple(times)))
    n_at_risk = np.arange(10, 0, -1)
    surv = np.cumprod(1 - 1 / n_at_risk)
    with np.errstate(divide="ignore", invalid="ignore"):
        var = np.cumsum(1 / (n_at_risk * (n_at_risk - 1)))
        w = 1.959963984540054 * np.sqrt(var) / np.abs(np.log(surv))
        low, high = surv ** np.exp(w), surv ** np.exp(-w)
    first = lambda s: float(times[np.nonzero(np.nan_to_num(s, nan=0.0) <= 0.5 + 1e-12)[0][0]])  # noqa: E731
    assert km.median == 500.0
    assert (km.ci_low, km.ci_high) == (first(low), first(np.where(surv > 0, high, 1.0)))
    assert (km.ci_low, km.ci_high) == (100.0, 800.0)  # S(100) = 0.9 already has a lower bound of 0.47
    # a narrower confidence gives a narrower interval (the band depends on it)
    narrow = kaplan_meier(runs(solved=tuple(times)), confidence=0.5)
    assert km.ci_low < narrow.ci_low <= 500.0 <= narrow.ci_high < km.ci_high


def test_a_single_solved_run_bounds_the_median_from_below_only():
    # S drops from 1 to 0 at 100: the band is undefined there, counted as reaching 0 below and 1 above
    km = kaplan_meier(runs(solved=(100,)))
    assert (km.median, km.ci_low, km.ci_high) == (100.0, 100.0, None)


def test_a_run_censored_before_the_first_solve_bounds_nothing():
    # censored at 300 (S = 1 there, the band undefined): the lower bound is the first solve, at 500,
    # where S = 3/4 and the band's lower curve is 0.75 ** exp(1.96 sqrt(1/12) / -log 0.75) = 0.13
    km = kaplan_meier(runs(solved=(500, 800), stopped=(300, 9000, 9000)))
    assert (km.median, km.ci_low, km.ci_high) == (800.0, 500.0, None)


def test_log_rank_names_its_groups_and_needs_both():
    fast = runs(solved=(100, 120, 140), method="coher")
    slow = runs(solved=(300,), stopped=(1000, 1000), method="her")
    t = log_rank(fast, slow, "coher", "her")
    from scipy import stats as sps

    from coher_kit.sweep.stats import _censored

    want = sps.logrank(_censored(fast), _censored(slow))
    assert (t.a, t.b) == ("coher", "her") and t.statistic == pytest.approx(want.statistic)
    assert log_rank([], slow, "coher", "her") is None and log_rank(fast, [], "coher", "her") is None
