"""What the preview's rollout button needs from a policy, and where it gets one.

Any object with `act(observation) -> action` plays a rollout: the observation is the goal env's
dict (`observation`, `achieved_goal`, `desired_goal`), the action a (4,) array in [-1, 1] (Fetch
semantics). `RandomPolicy` is the default; `load_policy(run_dir)` reads a trained actor through the
trainer's own reader (`coher_kit.train.api.load_policy`: policy_final.pt, else policy_best.pt).
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

ERR_NO_TRAINER = "--policy {run}: this installation has no trainer (coher_kit.train.api) to read policies with"
ERR_DIMS = (
    "--policy {run}: the policy was trained on observations of size {o} and goals of size {g}; "
    "this curriculum's env gives {eo} and {eg} (a run of another task?)"
)


class PolicyError(ValueError):
    """A policy could not be loaded or does not fit the env (the message names the run)."""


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


class TrainedPolicy:
    """The deterministic actor of a coher-kit run: pi(normalise([o, g])), as `coher-kit evaluate` plays it.

    state: the dict the trainer saves (obs_dims [o, g, a], hidden_sizes, actor, normalizer, stage).
    """

    def __init__(self, state: dict, source: Path):
        import torch

        from coher_kit.train.networks import Actor
        from coher_kit.train.normalizer import RunningNormalizer

        o, g, a = (int(v) for v in state["obs_dims"])
        self.obs_dims = (o, g, a)
        self.stage = state.get("stage")
        self.source = Path(source)
        self.actor = Actor(o + g, a, tuple(state["hidden_sizes"]))
        self.actor.load_state_dict(state["actor"])
        self.actor.eval()
        self.normalizer = RunningNormalizer(o + g)
        self.normalizer.load_state_dict(state["normalizer"])
        self._torch = torch

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        x = self.normalizer.normalize(np.concatenate([observation["observation"], observation["desired_goal"]]))
        with self._torch.no_grad():
            return self.actor(self._torch.as_tensor(x[None])).numpy()[0].astype(float)

    def check_fits(self, env, run: Path) -> None:
        """PolicyError unless the env's observation and goal sizes are those it was trained on."""
        eo = env.observation_space["observation"].shape[0]
        eg = env.observation_space["desired_goal"].shape[0]
        o, g, _ = self.obs_dims
        if (o, g) != (eo, eg):
            raise PolicyError(ERR_DIMS.format(run=run, o=o, g=g, eo=eo, eg=eg))


def load_policy(run: Path) -> TrainedPolicy:
    """The trained policy of a run directory (final, else best)."""
    try:
        from coher_kit.train import api
    except ImportError:
        raise PolicyError(ERR_NO_TRAINER.format(run=run)) from None
    try:
        state, path = api.load_policy(Path(run))
        return TrainedPolicy(state, path)
    except api.PolicyError as e:
        raise PolicyError(f"--policy {run}: {e}") from None
    except (KeyError, TypeError, ValueError, RuntimeError) as e:  # a dict that is not a coher-kit policy
        raise PolicyError(f"--policy {run}: not a coher-kit policy file ({type(e).__name__}: {e})") from None
