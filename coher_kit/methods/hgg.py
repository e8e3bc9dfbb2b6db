"""Hindsight Goal Generation (Ren et al., NeurIPS 2019) as a goal-selection plug-in.

Each cycle HGG pairs K (initial, desired) goal pairs of fresh resets with achieved trajectories
from a pool, by a min-cost bipartite matching of

    cost(i, j) = c * |traj_i[0] - init_j| + min_t ( |traj_i[t] - g*_j| - V(s0_i, traj_i[t]) / (L / max_dis / (1 - gamma)) )

and explores each of the K episodes towards the matched intermediate goal traj_i[argmin_t].

Follows the original paper and code (Stilwell-Git/Hindsight-Goal-Generation, learner/hgg.py):
c = 3, L = 5, K = 50 per cycle, a pool of 1000 trajectories (padded by repetition until full),
value clipped to [-1/(1-gamma), 0], only trajectories whose object moved > 0.01 m enter the pool,
Fetch exploration noise N(0, distance_threshold) on x and y of the intermediate goal, max_dis the
largest initial-to-desired distance over resets. Differs: the matching is scipy's
`linear_sum_assignment` (Hungarian / Jonker-Volgenant) on the K x pool cost matrix instead of the
original's hand-written C min-cost max-flow; both find a min-cost assignment of every desired goal
to a distinct trajectory, so the selected set is the same up to ties.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.optimize import linear_sum_assignment


@dataclasses.dataclass(frozen=True)
class HGGConfig:
    c: float = 3.0  # weight of the initial-state distance (HGG paper: c)
    L: float = 5.0  # Lipschitz constant of the value term (HGG paper: L)
    pool_size: int = 1000  # achieved trajectories kept
    goals_per_cycle: int = 50  # K
    min_move_m: float = 0.01  # admission: the achieved goal must move this much
    noise_xy_m: float | None = None  # None: the distance threshold, as the original for Fetch


class TrajectoryPool:
    """Ring buffer of achieved-goal trajectories (T+1, goal_dim) with their initial observations."""

    def __init__(self, capacity: int):
        self.capacity = capacity
        self.trajs: list[np.ndarray] = []
        self.init_obs: list[np.ndarray] = []
        self.count = 0

    def admit(self, traj: np.ndarray, init_obs: np.ndarray, min_move_m: float) -> bool:
        """Insert when the achieved goal moved more than min_move_m (start to end); returns whether."""
        traj = np.asarray(traj, dtype=np.float64)
        if np.linalg.norm(traj[-1] - traj[0]) <= min_move_m:
            return False
        slot = self.count % self.capacity
        if len(self.trajs) < self.capacity:
            self.trajs.append(traj.copy())
            self.init_obs.append(np.asarray(init_obs, dtype=np.float64).copy())
        else:
            self.trajs[slot], self.init_obs[slot] = traj.copy(), np.asarray(init_obs, dtype=np.float64).copy()
        self.count += 1
        return True

    def padded(self) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """The pool repeated up to capacity (the original pads so the matching is always complete)."""
        if not self.trajs:
            return [], []
        reps = -(-self.capacity // len(self.trajs))
        return (self.trajs * reps)[: self.capacity], (self.init_obs * reps)[: self.capacity]

    def state(self) -> dict:
        return {"trajs": [t.tolist() for t in self.trajs], "init_obs": [o.tolist() for o in self.init_obs],
                "count": self.count}

    def load(self, state: dict) -> None:
        self.trajs = [np.asarray(t) for t in state["trajs"]]
        self.init_obs = [np.asarray(o) for o in state["init_obs"]]
        self.count = int(state["count"])


def matching_costs(trajs, values, initial_goals, desired_goals, c: float, L: float, max_dis: float,
                   gamma: float) -> tuple[np.ndarray, np.ndarray]:
    """Cost matrix (K desired x N trajectories) and, per pair, the time index of the best goal.

    trajs: N arrays (T_i, d) of achieved goals; values: N arrays (T_i,) of V(s0_i, traj_i[t]).
    """
    k, n = len(desired_goals), len(trajs)
    costs = np.empty((k, n))
    best_t = np.empty((k, n), dtype=np.int64)
    scale = L / max_dis / (1.0 - gamma)
    init = np.asarray(initial_goals, dtype=np.float64)
    des = np.asarray(desired_goals, dtype=np.float64)
    for i, (traj, v) in enumerate(zip(trajs, values)):
        v = np.clip(np.asarray(v, dtype=np.float64), -1.0 / (1.0 - gamma), 0.0)
        # (K, T): distance of every trajectory point to every desired goal, minus the value bonus
        res = np.linalg.norm(traj[None, :, :] - des[:, None, :], axis=-1) - v[None, :] / scale
        best_t[:, i] = np.argmin(res, axis=1)
        costs[:, i] = res[np.arange(k), best_t[:, i]] + c * np.linalg.norm(traj[0][None] - init, axis=1)
    return costs, best_t


def match(costs: np.ndarray) -> np.ndarray:
    """Min-cost assignment of every desired goal (row) to a distinct trajectory (column)."""
    rows, cols = linear_sum_assignment(costs)
    out = np.empty(costs.shape[0], dtype=np.int64)
    out[rows] = cols
    return out


def select_goals(pool: TrajectoryPool, value_fn, initial_goals, desired_goals, cfg: HGGConfig, max_dis: float,
                 gamma: float) -> np.ndarray:
    """The K intermediate goals to explore towards (before noise). value_fn(init_obs, goals) -> V.

    Until the pool holds a trajectory, the desired goals themselves (as the original)."""
    desired_goals = np.asarray(desired_goals, dtype=np.float64)
    trajs, inits = pool.padded()
    if not trajs:
        return desired_goals.copy()
    values = [np.asarray(value_fn(o, t)) for o, t in zip(inits, trajs)]
    costs, best_t = matching_costs(trajs, values, initial_goals, desired_goals, cfg.c, cfg.L, max_dis, gamma)
    chosen = match(costs)
    return np.stack([trajs[i][best_t[j, i]] for j, i in enumerate(chosen)])


def add_xy_noise(goals: np.ndarray, std: float, rng: np.random.Generator) -> np.ndarray:
    out = np.array(goals, dtype=np.float64)
    out[..., :2] += rng.normal(0.0, std, size=out[..., :2].shape)
    return out
