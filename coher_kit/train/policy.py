"""A trained policy read back from its run directory: the one reader that `coher-kit evaluate`,
`coher-kit preview --run` and the Python API (`coher_kit.load_policy`) share.

`load_policy(run_dir).act(obs)` plays the deterministic actor pi(normalise([o, g])) on one
goal-env observation dict (`observation`, `achieved_goal`, `desired_goal`) and returns the action,
a (4,) float array in [-1, 1] (Fetch semantics).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

POLICY_FILES = {"final": ("policy_final.pt", "policy_best.pt"), "best": ("policy_best.pt", "policy_final.pt")}
POLICY_CHOICES = ("final", "best", "latest")  # latest: the actor of the run's latest checkpoint
ERR_DIMS = (
    "{run}: the policy was trained on observations of size {o} and goals of size {g}; "
    "this curriculum's env gives {eo} and {eg} (a run of another task?)"
)


class PolicyError(RuntimeError):
    """A run directory without a readable policy, or a policy that does not fit the env."""


def _torch_load(path: Path, what: str, data: bytes | None = None) -> dict:
    """torch.load of a file (or of its bytes, already read); PolicyError naming it when unreadable."""
    import io

    import torch

    try:
        return torch.load(path if data is None else io.BytesIO(data), map_location="cpu", weights_only=False)
    except Exception as e:  # noqa: BLE001 - any unpickling failure means a corrupt file
        raise PolicyError(f"{path}: unreadable {what} ({type(e).__name__}: {e})") from None


def read_policy_state(run_dir: str | Path, which: str = "final") -> tuple[dict, Path]:
    """The state dict the trainer saved (obs_dims [o, g, a], hidden_sizes, actor, normalizer,
    stage) and its file: policy_final.pt first for `final`, policy_best.pt first for `best`;
    `latest`: the actor and normaliser of the latest checkpoint (a run still going or stopped
    unfinished), with the sizes of the run's policy file (the same networks)."""
    if which not in POLICY_CHOICES:
        raise PolicyError(f"unknown policy '{which}' (final, best or latest)")
    if which == "latest":
        return _latest_checkpoint_policy(Path(run_dir))
    for name in POLICY_FILES[which]:
        path = Path(run_dir) / name
        if path.exists():
            return _torch_load(path, "policy"), path
    raise PolicyError(f"{run_dir}: no policy_final.pt or policy_best.pt (is this a coher-kit run directory?)")


def _latest_checkpoint_policy(run_dir: Path) -> tuple[dict, Path]:
    from coher_kit.train.rundir import ChecksumError, latest_checkpoint_in, read_checkpoint_files

    ckpt = latest_checkpoint_in(run_dir / "checkpoints")
    if ckpt is None:
        raise PolicyError(f"{run_dir}: no checkpoint yet (checkpoints/latest is missing); try --policy final")
    path = ckpt / "state.pt"
    try:
        data = read_checkpoint_files(ckpt, ("state.pt",))["state.pt"]
    except ChecksumError:
        raise PolicyError(f"{path}: does not match its manifest (a corrupt or half-written checkpoint)") from None
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise PolicyError(f"{ckpt}: unreadable checkpoint ({type(e).__name__}: {e})") from None
    state = _torch_load(path, "checkpoint", data)
    try:
        agent, scheduler = state["agent"], state["scheduler"]
        dims = state.get("obs_dims")  # older checkpoints lack it: the sizes of a policy file of the run
        if dims is None:
            try:
                dims = read_policy_state(run_dir, "final")[0]["obs_dims"]
            except PolicyError:  # none yet (a fork before its first evaluation): checked against the env's sum
                weights = [v for k, v in agent["actor"].items() if k.endswith("weight")]
                dims = [None, None, int(weights[-1].shape[0])]
        return {"obs_dims": dims, "hidden_sizes": state["config"]["hidden_sizes"], "actor": agent["actor"],
                "normalizer": agent["normalizer"], "stage": scheduler["stage"],
                "episodes": scheduler.get("episodes")}, path
    except (KeyError, TypeError, AttributeError, IndexError) as e:
        raise PolicyError(f"{path}: not a coher-kit checkpoint ({type(e).__name__}: {e})") from None


class TrainedPolicy:
    """The deterministic actor of a coher-kit run. stage: the stage it was saved on (0-based);
    source: the policy file."""

    def __init__(self, state: dict, source: Path):
        import torch

        from coher_kit.train.networks import Actor
        from coher_kit.train.normalizer import RunningNormalizer

        o, g, a = (None if v is None else int(v) for v in state["obs_dims"])
        self.obs_dims = (o, g, a)  # o and g None: only their sum is known (the actor's input)
        self.stage = state.get("stage")
        self.source = Path(source)
        self.in_dim = o + g if o is not None else int(np.asarray(state["normalizer"]["sum"]).size)
        self.actor = Actor(self.in_dim, a, tuple(state["hidden_sizes"]))
        self.actor.load_state_dict(state["actor"])
        self.actor.eval()
        self.normalizer = RunningNormalizer(self.in_dim)
        self.normalizer.load_state_dict(state["normalizer"])
        self._torch = torch

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """Action (act_dim,) in [-1, 1] for one goal-env observation dict."""
        x = self.normalizer.normalize(np.concatenate([observation["observation"], observation["desired_goal"]]))
        with self._torch.no_grad():
            return self.actor(self._torch.as_tensor(x[None])).numpy()[0].astype(float)

    def check_fits(self, env, run: Path | str) -> None:
        """PolicyError unless the env's observation and goal sizes are those it was trained on."""
        eo = env.observation_space["observation"].shape[0]
        eg = env.observation_space["desired_goal"].shape[0]
        o, g, _ = self.obs_dims
        if o is None and self.in_dim != eo + eg:
            raise PolicyError(f"{run}: the policy takes observation and goal of {self.in_dim} values together; "
                              f"this curriculum's env gives {eo} + {eg} (a run of another task?)")
        if o is not None and (o, g) != (eo, eg):
            raise PolicyError(ERR_DIMS.format(run=run, o=o, g=g, eo=eo, eg=eg))


def load_policy(run_dir: str | Path, which: str = "final") -> TrainedPolicy:
    """The trained policy of a run directory (`final`: policy_final.pt, else policy_best.pt;
    `best`: the other way round). PolicyError with a one-line reason otherwise."""
    state, path = read_policy_state(run_dir, which)
    try:
        return TrainedPolicy(state, path)
    except (KeyError, TypeError, ValueError, RuntimeError) as e:  # a dict that is not a coher-kit policy
        raise PolicyError(f"{path}: not a coher-kit policy file ({type(e).__name__}: {e})") from None
