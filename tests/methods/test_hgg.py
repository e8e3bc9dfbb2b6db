"""HGG's selection step on small hand-made inputs with known answers."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from coher_kit.methods.hgg import HGGConfig, TrajectoryPool, add_xy_noise, match, matching_costs, select_goals


def test_match_is_the_cheapest_assignment():
    rng = np.random.default_rng(0)
    for _ in range(20):
        costs = rng.uniform(0, 10, size=(3, 5))
        chosen = match(costs)
        assert len(set(chosen)) == 3  # distinct trajectories
        best = min(itertools.permutations(range(5), 3), key=lambda p: sum(costs[j, p[j]] for j in range(3)))
        assert sum(costs[j, chosen[j]] for j in range(3)) == pytest.approx(sum(costs[j, best[j]] for j in range(3)))


def test_match_prefers_global_optimum_over_greedy():
    # greedy row by row would give row 0 column 0 (cost 1) and row 1 column 1 (cost 100)
    costs = np.array([[1.0, 2.0], [3.0, 100.0]])
    assert match(costs).tolist() == [1, 0]


def test_matching_costs_by_hand():
    traj = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]])
    values = np.array([0.0, -10.0, -40.0])  # inside the clip range [-1/(1-gamma), 0] = [-50, 0]
    init = np.array([[0.0, 1.0, 0.0]])
    desired = np.array([[2.0, 0.0, 0.0]])
    c, L, max_dis, gamma = 3.0, 5.0, 1.0, 0.98
    costs, best_t = matching_costs([traj], [values], init, desired, c, L, max_dis, gamma)
    scale = L / max_dis / (1 - gamma)  # 250
    res = [2.0 - 0.0 / scale, 1.0 + 10.0 / scale, 0.0 + 40.0 / scale]  # distance - V / scale
    assert best_t[0, 0] == int(np.argmin(res))
    assert costs[0, 0] == pytest.approx(min(res) + c * 1.0)


def test_values_are_clipped_to_the_return_range():
    traj = np.zeros((2, 3))
    low, clipped = matching_costs([traj], [np.array([-1e6, -1e6])], np.zeros((1, 3)), np.ones((1, 3)), 3, 5, 1, 0.98)[0], \
        matching_costs([traj], [np.array([-50.0, -50.0])], np.zeros((1, 3)), np.ones((1, 3)), 3, 5, 1, 0.98)[0]
    assert low[0, 0] == pytest.approx(clipped[0, 0])


def test_pool_admission_ring_and_padding():
    pool = TrajectoryPool(capacity=3)
    still = np.zeros((5, 3))
    assert not pool.admit(still, np.zeros(4), 0.01)  # object never moved: not admitted
    moved = [np.linspace([0, 0, 0], [0.1 * (k + 1), 0, 0], 5) for k in range(4)]
    for k, t in enumerate(moved):
        assert pool.admit(t, np.full(4, k), 0.01)
    assert len(pool.trajs) == 3 and pool.count == 4
    assert pool.trajs[0][-1, 0] == pytest.approx(0.4)  # the 4th overwrote the oldest slot
    small = TrajectoryPool(capacity=5)
    small.admit(moved[0], np.zeros(4), 0.01)
    small.admit(moved[1], np.zeros(4), 0.01)
    trajs, inits = small.padded()
    assert len(trajs) == 5 and [t[-1, 0] for t in trajs] == pytest.approx([0.1, 0.2, 0.1, 0.2, 0.1])


def test_select_goals_moves_towards_the_desired_goal():
    pool = TrajectoryPool(capacity=4)
    # two trajectories starting where the episodes start; the second gets closer to the goal
    pool.admit(np.array([[0, 0, 0], [0.1, 0, 0]], dtype=float), np.zeros(4), 0.01)
    pool.admit(np.array([[0, 0, 0], [0.3, 0, 0], [0.5, 0, 0]], dtype=float), np.zeros(4), 0.01)
    goals = select_goals(pool, lambda obs, t: np.zeros(len(t)), np.zeros((2, 3)), np.array([[1.0, 0, 0], [1.0, 0, 0]]),
                         HGGConfig(), max_dis=1.0, gamma=0.98)
    assert sorted(goals[:, 0].tolist()) == pytest.approx([0.5, 0.5])  # padded pool holds it twice


def test_empty_pool_explores_the_desired_goals_and_noise_is_xy_only():
    des = np.array([[1.0, 2.0, 3.0]])
    out = select_goals(TrajectoryPool(3), None, np.zeros((1, 3)), des, HGGConfig(), 1.0, 0.98)
    assert np.array_equal(out, des)
    noisy = add_xy_noise(np.zeros((1000, 3)), 0.05, np.random.default_rng(0))
    assert np.all(noisy[:, 2] == 0) and noisy[:, :2].std() == pytest.approx(0.05, rel=0.1)


def test_goal_noise_continues_after_a_checkpoint_round_trip():
    """A resumed HGG run draws the noise an uninterrupted one would, not the stream's start again."""
    import copy

    from coher_kit.methods.plugins import HGGGoals

    def tasks(n):
        return {"ag": np.tile([1.3, 0.7, 0.42], (n, 1)), "g": np.tile([1.4, 0.8, 0.42], (n, 1))}

    def make():
        return HGGGoals(HGGConfig(goals_per_cycle=3), 0.98, tasks, lambda o, t: np.zeros(len(t)),
                        {"distance_threshold": 0.05, "has_object": True}, np.random.default_rng(0))

    a = make()
    first = a.options(3)  # one cycle: the queue is empty again
    saved = copy.deepcopy(a.state_dict())
    want = a.options(3)
    assert want != first  # fresh noise per cycle (else the comparison below proves nothing)
    b = make()
    b.load_state_dict(saved)
    assert b.options(3) == want


def test_admission_compares_the_last_point_with_the_first():
    pool = TrajectoryPool(capacity=4)
    # moved away and came back: start and end coincide (away from the origin), not admitted
    back = np.array([[1.0, 0, 0], [1.5, 0, 0], [1.5, 0, 0], [1.0, 0, 0]])
    assert not pool.admit(back, np.zeros(2), 0.01)
    # exactly the minimum move is not more than it
    assert not pool.admit(np.array([[0.0, 0, 0], [0.5, 0, 0], [0.25, 0, 0]]), np.zeros(2), 0.25)
    assert pool.admit(np.array([[0.0, 0, 0], [0.0, 0, 0], [0.26, 0, 0]]), np.zeros(2), 0.25)
    assert pool.count == 1


def test_the_pool_stores_float_copies_of_trajectories_and_initial_observations():
    pool = TrajectoryPool(capacity=2)
    obs = [np.array([1, 2]), np.array([3, 4]), np.array([5, 6])]
    for k, o in enumerate(obs):
        assert pool.admit([[0, 0, 0], [k + 1, 0, 0]], o, 0.01)  # integer lists: stored as float
        o[0] = -9  # the caller's array changes afterwards; the pool keeps what it was given
    assert [o.tolist() for o in pool.init_obs] == [[5.0, 6.0], [3.0, 4.0]]  # the third overwrote slot 0
    assert all(o.dtype == np.float64 for o in pool.init_obs) and all(t.dtype == np.float64 for t in pool.trajs)
    assert [t[-1, 0] for t in pool.trajs] == [3.0, 2.0]


def test_the_pool_state_round_trips():
    pool = TrajectoryPool(capacity=3)
    for k in range(4):
        pool.admit(np.array([[0.0, 0, 0], [0.1 * (k + 1), 0, 0]]), np.full(2, k), 0.01)
    back = TrajectoryPool(capacity=3)
    back.load(pool.state())
    assert back.count == 4 and isinstance(back.count, int)
    assert [t.tolist() for t in back.trajs] == [t.tolist() for t in pool.trajs]
    assert [o.tolist() for o in back.init_obs] == [o.tolist() for o in pool.init_obs]
    # and it goes on as the original: the next trajectory overwrites the same slot
    for p in (pool, back):
        p.admit(np.array([[0.0, 0, 0], [0.9, 0, 0]]), np.full(2, 9), 0.01)
    assert [t[-1, 0] for t in back.trajs] == [t[-1, 0] for t in pool.trajs]


def test_matching_costs_by_hand_for_two_goals_two_trajectories():
    # max_dis 0.5: scale = L / max_dis / (1 - gamma) = 5 / 0.5 / 0.02 = 500
    a = np.array([[0.2, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]])
    b = np.array([[0.0, 0.5, 0.0], [0.0, 1.5, 0.0]])
    va, vb = np.array([0.0, -25.0, -50.0]), np.array([3.0, -10.0])  # +3 is clipped to 0
    init = np.array([[0.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    des = np.array([[2.0, 0.0, 0.0], [0.0, 2.0, 0.0]])
    costs, best_t = matching_costs([a, b], [va, vb], init, des, c=3.0, L=5.0, max_dis=0.5, gamma=0.98)
    scale = 500.0

    def by_hand(traj, v, j):
        v = np.clip(v, -50.0, 0.0)
        res = np.linalg.norm(traj - des[j], axis=1) - v / scale
        return int(np.argmin(res)), res.min() + 3.0 * np.linalg.norm(traj[0] - init[j])

    for j in range(2):
        for i, (traj, v) in enumerate(((a, va), (b, vb))):
            t, cost = by_hand(traj, v, j)
            assert best_t[j, i] == t and costs[j, i] == pytest.approx(cost), (j, i)
    # a serves goal 0 with its last point and goal 1 with its first; b serves goal 0 with its first
    # point (its second one pays a value bonus) and goal 1 with its last: a time index per pair
    assert best_t.tolist() == [[2, 0], [0, 1]]


def test_the_value_function_sees_each_trajectorys_own_initial_observation():
    pool = TrajectoryPool(capacity=2)
    pool.admit(np.array([[0.0, 0, 0], [1.0, 0, 0]]), np.array([1.0]), 0.01)  # reaches the goal, a start of low value
    pool.admit(np.array([[0.0, 0, 0], [0.9, 0, 0]]), np.array([0.0]), 0.01)  # 0.1 short, a start of value 0
    # V = -50 everywhere for the first start: its bonus costs 50 / 250 = 0.2 > the 0.1 the other misses by
    goals = select_goals(pool, lambda o, t: np.full(len(t), -50.0 * o[0]), np.zeros((1, 3)), np.array([[1.0, 0, 0]]),
                         HGGConfig(), max_dis=1.0, gamma=0.98)
    assert goals.tolist() == [[0.9, 0.0, 0.0]]


def test_goal_noise_is_added_to_the_goals_xy():
    goals = [[1, 2, 3], [4, 5, 6]]  # integers: the noisy goals are floats
    out = add_xy_noise(goals, 0.05, np.random.default_rng(3))
    want = np.array(goals, dtype=float)
    want[:, :2] += np.random.default_rng(3).normal(0.0, 0.05, size=(2, 2))
    assert np.array_equal(out, want) and out.dtype == np.float64


def test_an_empty_pool_returns_the_desired_goals_as_floats():
    out = select_goals(TrajectoryPool(3), None, np.zeros((1, 3)), [[1, 2, 3]], HGGConfig(), 1.0, 0.98)
    assert out.dtype == np.float64 and out.tolist() == [[1.0, 2.0, 3.0]]
