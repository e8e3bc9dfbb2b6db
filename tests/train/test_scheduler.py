import pytest

from coher_kit.train.difficulty import DifficultyScheduler
from coher_kit.train.scheduler import SchedulerState, Shift, StageScheduler


def test_promotes_at_exact_threshold_with_paper_rule_and_not_with_strict_rule():
    paper = StageScheduler(deltas=(0.9, 0.9), eval_every=50)
    s = paper.add_episodes(paper.start(), 50)
    s2, shift = paper.record(s, 0.9)
    assert s2.stage == 1 and shift == Shift(50, 0, 1, 0.9)
    code = StageScheduler(deltas=(0.9, 0.9), eval_every=50, promotion=">")
    s3, shift = code.record(s, 0.9)
    assert s3.stage == 0 and shift is None
    assert code.record(s, 0.91)[0].stage == 1


def test_below_threshold_stays():
    sch = StageScheduler(deltas=(0.7, 0.7), eval_every=10)
    s, shift = sch.record(sch.add_episodes(sch.start(), 10), 0.6999)
    assert s == SchedulerState(stage=0, episodes=10, evaluations=1, evaluated_at=10) and shift is None


def test_passing_the_last_stage_finishes():
    sch = StageScheduler(deltas=(0.5, 0.6, 0.7), eval_every=10)
    s = sch.start()
    shifts = []
    for success in (0.5, 0.1, 0.6, 0.69, 0.7):
        s = sch.add_episodes(s, 10)
        s, shift = sch.record(s, success)
        shifts.append(shift)
    assert s.finished and s.reason == "passed" and s.stage == 2 and s.episodes == 50
    assert [x.episodes for x in shifts if x] == [10, 30, 50]
    assert shifts[-1] == Shift(50, 2, None, 0.7)


def test_her_starts_on_the_last_stage():
    sch = StageScheduler(deltas=(0.9, 0.9, 0.9, 0.9), eval_every=50, method="her")
    s = sch.start()
    assert s.stage == 3
    s, shift = sch.record(sch.add_episodes(s, 50), 0.95)
    assert s.finished and s.reason == "passed" and shift.to_stage is None


def test_budget_ends_the_run_and_a_final_pass_still_counts():
    sch = StageScheduler(deltas=(0.9, 0.9), eval_every=50, max_episodes=120)
    s = sch.add_episodes(sch.start(), 100)
    assert not s.finished
    s = sch.add_episodes(s, 20)
    assert s.finished and s.reason == "budget"
    s, _ = sch.record(s, 0.95)  # shift at the budget: still ends
    assert s.finished and s.reason == "budget" and s.stage == 1
    s, shift = sch.record(s, 0.95)
    assert s.reason == "passed" and shift.to_stage is None


@pytest.mark.parametrize("sch", [StageScheduler(deltas=(0.9,), eval_every=5),
                                 DifficultyScheduler(delta=0.9, stage=0, eval_every=5)], ids=["stages", "difficulty"])
def test_evaluation_cadence_counts_episodes_in_steps_of_several(sch):
    s, due = sch.start(), []
    for _ in range(6):
        s = sch.add_episodes(s, 2)
        due.append(sch.evaluation_due(s))
        if due[-1]:
            s, _ = sch.record(s, 0.0)
    assert due == [False, False, True, False, True, False]


def test_an_evaluation_at_the_budget_does_not_push_the_later_ones_back():
    # a run stopped at its budget (10) and resumed with a larger one (14) evaluates at 12 as well,
    # as a run started with 14 does: the cadence counts episodes, not evaluations
    from dataclasses import replace

    sch = StageScheduler(deltas=(0.9,), eval_every=4, max_episodes=10)
    s, at = sch.start(), []

    def play(sch, s):
        while not s.finished:
            s = sch.add_episodes(s, 1)
            if sch.evaluation_due(s) or (s.finished and at[-1:] != [s.episodes]):
                s, _ = sch.record(s, 0.0)
                at.append(s.episodes)
        return s

    s = play(sch, s)
    assert at == [4, 8, 10] and s.evaluated_at == 10
    s = play(replace(sch, max_episodes=14), replace(s, finished=False, reason=""))
    assert at == [4, 8, 10, 12, 14]


def test_bad_arguments():
    with pytest.raises(ValueError, match="unknown method 'hgg'"):
        StageScheduler(deltas=(0.9,), eval_every=5, method="hgg")
    with pytest.raises(ValueError, match="at least one stage"):
        StageScheduler(deltas=(), eval_every=5)
    with pytest.raises(ValueError) as e:
        StageScheduler(deltas=(), eval_every=5)
    assert str(e.value) == "a curriculum needs at least one stage"
    for every in (0, -1):
        with pytest.raises(ValueError) as e:
            StageScheduler(deltas=(0.9,), eval_every=every)
        assert str(e.value) == "eval_every must be positive"
    one = StageScheduler(deltas=(0.9,), eval_every=1)  # an evaluation after every episode
    assert one.evaluation_due(one.add_episodes(one.start(), 1))


def test_settled_is_the_promotion_decision_on_bounds_and_restore_reads_a_checkpoint():
    from dataclasses import asdict

    sch = StageScheduler(deltas=(0.9, 0.7), eval_every=10)
    s = sch.start()
    assert sch.settled(s, 0.9, 1.0) is True and sch.settled(s, 0.2, 0.89) is False and sch.settled(s, 0.5, 0.95) is None
    on_second = SchedulerState(stage=1, episodes=30, evaluations=3, evaluated_at=30)
    assert sch.settled(on_second, 0.7, 0.9) is True
    assert sch.restore(asdict(on_second)) == on_second
