"""CHER's selection step on small hand-made inputs with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from coher_kit.methods.cher import CHERConfig, lambda_at, nn_similarity, select


def _stars(centres, arm=0.01):
    """A centre and four satellites around each centre: every satellite's nearest neighbour is its centre."""
    pts = []
    for c in centres:
        c = np.asarray(c, dtype=float)
        pts.append(c)
        pts += [c + arm * np.array(v) for v in ((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0))]
    return np.array(pts)


def test_similarity_graph():
    goals = np.array([[0.0, 0, 0], [1.0, 0, 0], [3.0, 0, 0]])
    nn, sim = nn_similarity(goals)
    assert nn.tolist() == [1, 0, 1]
    d = np.array([1.0, 1.0, 2.0])
    assert sim == pytest.approx(np.exp(-(d**2) / d.mean() ** 2))


def test_a_point_is_never_its_own_neighbour_among_duplicates():
    # non-relabelled candidates share their episode's desired goal exactly
    goals = np.array([[0.0, 0, 0], [0.0, 0, 0], [0.0, 0, 0], [0.3, 0, 0], [0.32, 0, 0]])
    nn, _ = nn_similarity(goals)
    assert np.all(nn != np.arange(5)) and set(nn[:3]) <= {0, 1, 2} and nn[3:].tolist() == [4, 3]


class _Scripted:
    """A Generator stand-in whose choice() returns the given positions into the remaining candidates."""

    def __init__(self, picks):
        self.picks = list(picks)

    def choice(self, n, size, replace):
        return np.array(self.picks.pop(0))


def test_a_greedy_step_scores_every_candidate_against_the_selected_set():
    # 1-D goals in two pairs (0 <-> 1, 2 <-> 3): sim 0.169 for the first pair, 0.641 for the second;
    # proximity 0, 0.1, 0, 5; lambda 1. Step 1 sees candidates 0, 2, 1 and takes 2 (0.641). Step 2
    # sees 0, 1, 3: 0 gains 0.169, 1 gains 0.169 - 0.1, 3 gains 0.641 - 5, so 0. (The original code
    # would keep candidate 0's coverage from step 1, where 2 beat it, and take 1: see the docstring.)
    goals = np.array([[0.0, 0, 0], [0.1, 0, 0], [1.0, 0, 0], [1.05, 0, 0]])
    achieved = goals + np.array([[0, 0, 0], [0.1, 0, 0], [0, 0, 0], [5.0, 0, 0]])
    assert select(goals, achieved, 2, 1.0, _Scripted([[0, 2, 1], [0, 1, 2]])).tolist() == [2, 0]


def test_greedy_selection_prefers_diverse_goals():
    goals = _stars([(0, 0, 0), (1, 0, 0), (0, 1, 0)])
    # full greedy (every remaining candidate examined), no proximity term
    chosen = select(goals, goals, n_select=3, lam=0.0, rng=np.random.default_rng(0), sub_size=len(goals))
    assert sorted(chosen.tolist()) == [0, 5, 10]  # one centre per cluster, not two of the same cluster


def test_proximity_weight_prefers_goals_near_the_achieved_goal():
    rng = np.random.default_rng(1)
    goals = rng.uniform(-1, 1, size=(40, 3))
    achieved = goals.copy()
    far = np.arange(20)
    achieved[far] += 5.0  # half of the candidates have their relabelled goal far from the achieved goal
    chosen = select(goals, achieved, n_select=10, lam=100.0, rng=np.random.default_rng(2), sub_size=len(goals))
    assert set(chosen.tolist()).isdisjoint(far.tolist())


def test_lambda_grows_as_specified():
    assert lambda_at(0) == 1.0
    assert lambda_at(10_000) == pytest.approx(1.0001**10_000)
    assert lambda_at(10_000) == pytest.approx(math.e, rel=1e-3)
    assert lambda_at(5, CHERConfig(lambda_start=2.0, lambda_rate=0.5)) == pytest.approx(2.0 * 1.5**5)


def test_selection_is_distinct_sized_and_reproducible():
    goals = np.random.default_rng(3).normal(size=(128, 3))
    a = select(goals, goals * 0.9, 64, 1.0, np.random.default_rng(7))
    b = select(goals, goals * 0.9, 64, 1.0, np.random.default_rng(7))
    assert len(set(a.tolist())) == 64 and np.array_equal(a, b)
    with pytest.raises(ValueError, match="cannot select 200 of 128"):
        select(goals, goals, 200, 1.0, np.random.default_rng(0))


def test_the_cher_method_follows_the_original_where_nothing_is_given():
    """The authors' CHER: gamma = 1 - 1/T (0.99 for 100-step episodes) and a uniform replay (no EBP)
    for its candidates; a value given explicitly (a run's config.yaml) is kept."""
    from coher_kit.train.config import TrainConfig, build_config, comparable_settings

    cher = TrainConfig(method="cher")
    assert (cher.gamma, cher.prioritization) == (0.99, "uniform")
    assert (TrainConfig().gamma, TrainConfig().prioritization) == (0.98, "energy")  # the others: Table 2
    old = build_config({"method": "cher", "gamma": 0.98, "prioritization": "energy"})
    assert (old.gamma, old.prioritization) == (0.98, "energy")
    # a cher run's settings compare with cher's own defaults
    assert comparable_settings({"method": "cher"})["gamma"] == 0.99


def test_all_duplicate_candidates_are_fully_similar():
    # every distance is 0: exp(-0 / 0) is undefined, the similarity is 1 for all (nothing to tell apart)
    nn, sim = nn_similarity(np.zeros((4, 3)))
    assert sim.shape == (4,) and np.array_equal(sim, np.ones(4))
    assert all(nn[i] != i for i in range(4))


def test_all_candidates_can_be_selected_and_the_default_examines_three():
    goals = np.random.default_rng(5).normal(size=(10, 3))
    every = select(goals, goals, 10, 1.0, np.random.default_rng(2))
    assert sorted(every.tolist()) == list(range(10))
    with pytest.raises(ValueError, match="cannot select 11 of 10 candidates"):
        select(goals, goals, 11, 1.0, np.random.default_rng(2))
    assert np.array_equal(select(goals, goals, 6, 1.0, np.random.default_rng(4)),
                          select(goals, goals, 6, 1.0, np.random.default_rng(4), sub_size=CHERConfig().sub_size))
    assert CHERConfig().sub_size == 3  # the original's stochastic greedy subset


def test_a_tie_goes_to_the_first_candidate_examined():
    # two far-apart pairs at distance 1: every candidate covers its partner by the same similarity,
    # and with no proximity term all four gains tie; the first of the drawn subset is taken
    goals = np.array([[0.0, 0, 0], [1.0, 0, 0], [10.0, 0, 0], [11.0, 0, 0]])
    for seed in range(6):
        sub = np.random.default_rng(seed).choice(4, size=4, replace=False)
        first = select(goals, goals, 1, 0.0, np.random.default_rng(seed), sub_size=4)
        assert first.tolist() == [int(sub[0])]
