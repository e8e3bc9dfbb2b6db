"""The Python API in two functions: an env of a curriculum stage and a trained policy to act in it.

    import coher_kit

    env = coher_kit.make_env("curricula/reach_wall.yaml", stage="wall")
    policy = coher_kit.load_policy("runs/reach_wall-coher-s0")
    obs, _ = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(policy.act(obs))

Everything else (training, sweeps, reports, the Franka export) is the command line's.
"""

from __future__ import annotations

import os

from coher_kit.train.policy import PolicyError, TrainedPolicy, load_policy

__all__ = ["PolicyError", "TrainedPolicy", "load_policy", "make_env"]


def make_env(curriculum, stage: int | str = 0, render_mode: str | None = None, **kwargs):
    """The Fetch-style gymnasium goal env of a curriculum (a YAML path or a `Curriculum`) on one
    stage, by number (from 0) or name; `env.set_stage(...)` switches in place. kwargs go to
    `coher_kit.sim.env.StageEnv` (width, height, scenes_dir)."""
    from coher_kit.sim.env import StageEnv

    if isinstance(curriculum, (str, os.PathLike)):
        curriculum = os.fspath(curriculum)
    return StageEnv(curriculum, stage=stage, render_mode=render_mode, **kwargs)
