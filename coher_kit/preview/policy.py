"""What the preview's rollout button needs from a policy, and where it gets one.

Any object with `act(observation) -> action` plays a rollout: the observation is the goal env's
dict (`observation`, `achieved_goal`, `desired_goal`), the action a (4,) array in [-1, 1] (Fetch
semantics). `RandomPolicy` is the default; `load_policy(run_dir)` asks the trainer package for a
trained one (`coher_kit.train` must provide `load_policy(run_dir) -> object with act`).
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

ERR_NO_TRAINER = (
    "--policy {run}: loading trained policies needs coher_kit.train.load_policy, which this "
    "installation does not have yet; run without --policy for random rollouts"
)


class PolicyError(ValueError):
    """A policy could not be loaded (the message names the run)."""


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


def load_policy(run: Path) -> Policy:
    """A trained policy from a run directory, through the trainer's own loader."""
    try:
        train = importlib.import_module("coher_kit.train")
        loader = getattr(train, "load_policy", None)
    except ImportError:
        loader = None
    if loader is None:
        raise PolicyError(ERR_NO_TRAINER.format(run=run))
    try:
        policy = loader(Path(run))
    except (OSError, ValueError, KeyError, RuntimeError) as e:
        raise PolicyError(f"--policy {run}: {e}") from None
    if not isinstance(policy, Policy):
        raise PolicyError(f"--policy {run}: the trainer returned {type(policy).__name__}, which has no act()")
    return policy
