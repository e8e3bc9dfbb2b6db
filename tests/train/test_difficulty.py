"""The continuous-difficulty scheduler (`train --difficulty auto`): a pure state machine."""

from dataclasses import asdict, replace

import pytest

from coher_kit.train.difficulty import DifficultyScheduler, DifficultyState
from coher_kit.train.scheduler import Shift


def play(sch, successes, every=10):
    """Evaluate after every `every` episodes with the given success rates; the states after each."""
    s, states = sch.start(), []
    for success in successes:
        s, _ = sch.record(sch.add_episodes(s, every), success)
        states.append(s)
    return states


def test_raises_by_the_step_at_delta_and_finishes_when_s_1_passes():
    sch = DifficultyScheduler(delta=0.9, stage=3, eval_every=10)
    s = sch.start()
    assert (s.stage, s.s, s.step, s.passed_s) == (3, 0.0, 0.25, None)
    states = play(sch, [0.9, 0.95, 0.9, 1.0])
    assert [x.s for x in states] == [0.25, 0.5, 0.75, 1.0]
    assert [x.passed_s for x in states] == [0.0, 0.25, 0.5, 0.75] and not states[-1].finished
    s, shift = sch.record(sch.add_episodes(states[-1], 10), 0.9)
    assert s.finished and s.reason == "passed" and s.s == 1.0
    assert shift == Shift(50, 3, None, 0.9)


def test_below_delta_stays_and_a_raise_never_passes_1():
    sch = DifficultyScheduler(delta=0.9, stage=0, eval_every=10, start_step=0.5)
    states = play(sch, [0.89, 0.9, 0.6, 0.9, 0.9])
    assert [x.s for x in states] == [0.0, 0.5, 0.5, 1.0, 1.0]
    assert states[-1].finished
    # 0.6 after the raise to 0.5 is below delta but not below delta / 2: no collapse, the step stays
    assert states[2].step == 0.5 and not states[2].raised


def test_a_collapse_halves_the_step_and_goes_back_to_the_last_s_that_passed():
    sch = DifficultyScheduler(delta=0.8, stage=1, eval_every=10)
    states = play(sch, [0.8, 0.8, 0.39, 0.8, 0.5, 0.8])
    # 0 -> 0.25 -> 0.5, collapse (0.39 < 0.4): back to 0.25 with step 0.125; pass: 0.375; 0.5 at the
    # first evaluation after that raise is no collapse (>= 0.4); pass: 0.5
    assert [x.s for x in states] == [0.25, 0.5, 0.25, 0.375, 0.375, 0.5]
    assert [x.step for x in states] == [0.25, 0.25, 0.125, 0.125, 0.125, 0.125]
    assert [x.raised for x in states] == [True, True, False, True, False, True]


def test_only_the_first_evaluation_after_a_raise_can_collapse():
    sch = DifficultyScheduler(delta=0.8, stage=0, eval_every=10)
    states = play(sch, [0.8, 0.5, 0.0])  # 0.5 right after the raise: no collapse; then 0.0 is not "after a raise"
    assert [x.s for x in states] == [0.25, 0.25, 0.25] and states[-1].step == 0.25


def test_the_step_stops_halving_at_min_step():
    sch = DifficultyScheduler(delta=0.9, stage=0, eval_every=10, start_step=0.25, min_step=0.125)
    states = play(sch, [0.9, 0.0, 0.9, 0.0, 0.9, 0.0])
    assert [x.step for x in states] == [0.25, 0.125, 0.125, 0.125, 0.125, 0.125]
    assert [x.s for x in states] == [0.25, 0.0, 0.125, 0.0, 0.125, 0.0]


def test_collapse_threshold_is_a_setting_and_zero_turns_it_off():
    never = DifficultyScheduler(delta=0.9, stage=0, eval_every=10, collapse=0.0)
    assert [x.s for x in play(never, [0.9, 0.0])] == [0.25, 0.25]
    strict = DifficultyScheduler(delta=0.9, stage=0, eval_every=10, collapse=1.0)
    assert [x.s for x in play(strict, [0.9, 0.89])] == [0.25, 0.0]


def test_the_change_event_says_what_happened():
    sch = DifficultyScheduler(delta=0.8, stage=0, eval_every=10)
    a = sch.add_episodes(sch.start(), 10)
    b, _ = sch.record(a, 0.85)
    assert sch.change(a, b, 0.85) == {"event": "difficulty", "episodes": 10, "reason": "raised", "s_from": 0.0,
                                      "s": 0.25, "step": 0.25, "success": 0.85}
    c, _ = sch.record(sch.add_episodes(b, 10), 0.1)
    assert sch.change(b, c, 0.1)["reason"] == "collapsed" and c.s == 0.0 and c.step == 0.125
    d, _ = sch.record(sch.add_episodes(c, 10), 0.5)
    assert sch.change(c, d, 0.5) is None


def test_settled_decides_early_only_where_both_the_pass_and_the_collapse_are_certain():
    sch = DifficultyScheduler(delta=0.8, stage=0, eval_every=10)
    calm = sch.start()
    raised = replace(calm, s=0.25, passed_s=0.0, raised=True)
    assert sch.settled(calm, 0.8, 1.0) is True
    assert sch.settled(calm, 0.1, 0.79) is False
    assert sch.settled(calm, 0.1, 0.85) is None
    assert sch.settled(raised, 0.3, 0.79) is None  # below delta, but collapse (< 0.4) still open
    assert sch.settled(raised, 0.1, 0.39) is False  # a collapse whatever the rest give
    assert sch.settled(raised, 0.45, 0.79) is False  # no pass and no collapse, certain


def test_the_budget_ends_the_run_and_a_checkpoint_round_trip():
    # the cadence is the stage scheduler's (tests/train/test_scheduler.py tests both)
    sch = DifficultyScheduler(delta=0.9, stage=0, eval_every=5, max_episodes=12)
    s = sch.add_episodes(sch.start(), 10)
    s, _ = sch.record(s, 0.95)
    assert not s.finished and s.s == 0.25
    s = sch.add_episodes(s, 2)
    assert s.finished and s.reason == "budget"
    assert sch.restore(asdict(s)) == s and isinstance(sch.restore(asdict(s)), DifficultyState)


def test_bad_arguments():
    with pytest.raises(ValueError, match="min_step <= start_step"):
        DifficultyScheduler(delta=0.9, stage=0, eval_every=5, start_step=0.1, min_step=0.2)
    with pytest.raises(ValueError, match=r"collapse must be in \[0, 1\]"):
        DifficultyScheduler(delta=0.9, stage=0, eval_every=5, collapse=2.0)
    with pytest.raises(ValueError, match="eval_every must be positive"):
        DifficultyScheduler(delta=0.9, stage=0, eval_every=0)
