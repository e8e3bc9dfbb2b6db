"""What the preview's rollout button needs from a policy, and where it gets one.

Any object with `act(observation) -> action` plays a rollout: the observation is the goal env's
dict (`observation`, `achieved_goal`, `desired_goal`), the action a (4,) array in [-1, 1] (Fetch
semantics). `RandomPolicy` is the default; a trained one comes from `coher_kit.load_policy(run)`
(`coher_kit.train.policy`, the reader `coher-kit evaluate` uses too).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from coher_kit.train.policy import PolicyError, TrainedPolicy, load_policy

__all__ = ["Policy", "PolicyError", "RandomPolicy", "TrainedPolicy", "load_policy"]


@runtime_checkable
class Policy(Protocol):
    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """Action (act_dim,) in [-1, 1] for one goal-env observation dict."""
        ...


class RandomPolicy:
    """Uniform random actions in [-1, 1]^act_dim from a seeded generator (same seed, same rollout)."""

    def __init__(self, act_dim: int = 4, seed: int = 0):
        self.act_dim = act_dim
        self.rng = np.random.default_rng(seed)

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        return self.rng.uniform(-1.0, 1.0, self.act_dim)
