"""Curriculum-guided HER (Fang et al., NeurIPS 2019) as a replay-sampling plug-in.

Per batch CHER draws more HER-relabelled candidate transitions than it trains on (128 for 64),
builds a 1-nearest-neighbour similarity graph over the candidates' goals, sim = exp(-d^2 / mean(d)^2),
and picks the batch by stochastic greedy maximisation of

    F(A) = facility location (diversity) of A over the candidates  -  lambda * sum_{a in A} |g_a - ag_a|

(proximity: relabelled goals close to the achieved goal are preferred early), 3 random candidates
per greedy step ("lazier than lazy greedy"), lambda = (1 + 1e-4)^learning_step.

Follows the original code (baselines/cher/her.py, `lazier_and_goals_sample_kg` and `fa`) in the
graph (each candidate covers only the candidate whose nearest other candidate it is), the
similarity, the proximity term, lambda's schedule and the sub-sample size. Differs:
* Every candidate of a greedy step is scored against the coverage of the selected set, and only the
  chosen one's coverage is kept: the greedy of facility location that the CHER paper describes. The
  original code assigns `max_set` inside its loop over the 3 candidates, so each is scored against
  the coverage of the best one seen before it, and the coverage of candidates it beat stays in the
  set (their gain counts 0 in later steps). That weakens the diversity term: with every candidate
  examined, one centre per cluster is no longer picked (tests/methods/test_cher.py). Batches differ
  from the original's: 73-79% of 64 in common for the same draws (128 random candidates, lambda 1-20).
* The nearest-neighbour graph uses scipy's cKDTree instead of scikit-learn, with scikit-learn's rule
  that a point is never its own neighbour, also among exact duplicates (candidates that were not
  relabelled share their episode's goal).
* Randomness comes from an explicit numpy Generator (reproducible) instead of Python's `random`.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.spatial import cKDTree


@dataclasses.dataclass(frozen=True)
class CHERConfig:
    candidates: int = 128
    selected: int = 64
    sub_size: int = 3
    lambda_rate: float = 1e-4  # lambda = lambda_start * (1 + rate)^step
    lambda_start: float = 1.0


def lambda_at(step: int, cfg: CHERConfig = CHERConfig()) -> float:
    """The proximity weight after `step` learning steps (batches)."""
    return cfg.lambda_start * (1.0 + cfg.lambda_rate) ** step


def nn_similarity(goals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each candidate i: its nearest other candidate nn[i] and sim[i] = exp(-d_i^2 / mean(d)^2)."""
    goals = np.asarray(goals, dtype=np.float64)
    d, idx = cKDTree(goals).query(goals, k=2)
    # among exact duplicates the point itself may come second: then the first is another point
    # at distance 0 (scikit-learn's kneighbors_graph never returns the point itself either)
    second = idx[:, 1] != np.arange(len(goals))
    d, nn = np.where(second, d[:, 1], d[:, 0]), np.where(second, idx[:, 1], idx[:, 0])
    mean = d.mean()
    sim = np.exp(-(d**2) / mean**2) if mean > 0 else np.ones_like(d)
    return nn, sim


def select(goals, achieved, n_select: int, lam: float, rng: np.random.Generator, sub_size: int = 3) -> np.ndarray:
    """Indices of n_select candidates chosen by stochastic greedy facility location minus proximity."""
    goals, achieved = np.asarray(goals, dtype=np.float64), np.asarray(achieved, dtype=np.float64)
    n = len(goals)
    if n_select > n:
        raise ValueError(f"cannot select {n_select} of {n} candidates")
    nn, sim = nn_similarity(goals)
    proximity = np.linalg.norm(goals - achieved, axis=1)
    covered = np.zeros(n)  # current max similarity of each candidate to the selected set
    remaining = list(range(n))
    chosen = []
    for _ in range(n_select):
        sub = rng.choice(len(remaining), size=min(sub_size, len(remaining)), replace=False)
        best, best_gain, best_cov = None, -np.inf, None
        for s in sub:
            k = remaining[s]
            gain_cov = np.where(nn == k, np.maximum(sim, covered), covered)  # k covers those whose NN it is
            gain = (gain_cov - covered).sum() - lam * proximity[k]
            if gain > best_gain:
                best, best_gain, best_cov = s, gain, gain_cov
        chosen.append(remaining.pop(best))
        covered = best_cov
    return np.array(chosen)
