"""N StageEnvs stepped together on worker threads.

MuJoCo releases the GIL inside mj_step, which is most of a step's cost, so threads in one
process use every core without the pickling and pipe round trips of worker processes
(benchmarks/bench_env.py measures both; threads won on this 2-core machine). All envs run in
lockstep: the Fetch/HER episode has a fixed length, so there is no auto-reset; call reset() after
`episode_steps` steps (the truncated flags say when).
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from coher_kit.curriculum.models import Curriculum
from coher_kit.sim.env import StageEnv, compile_models


class StageVecEnv:
    """`num_envs` copies of one curriculum's env; batched arrays in, batched arrays out.

    Observations are dicts of arrays with a leading (num_envs,) axis; actions are (num_envs, 4).
    workers: threads (default: one per core, at most num_envs); 0 steps in the calling thread.
    """

    def __init__(
        self,
        curriculum: str | os.PathLike | Curriculum,
        num_envs: int,
        stage: int = 0,
        workers: int | None = None,
        scenes_dir: str | os.PathLike | None = None,
    ):
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer; got {num_envs!r}")
        if not isinstance(curriculum, Curriculum):
            from coher_kit.curriculum.loader import load_curriculum

            curriculum = load_curriculum(curriculum)
        models = compile_models(curriculum, scenes_dir)  # once; each env copies them
        self.envs = [StageEnv(curriculum, stage=stage, _models=models) for _ in range(num_envs)]
        self.num_envs = num_envs
        first = self.envs[0]
        self.curriculum = curriculum
        self.single_observation_space = self.observation_space = first.observation_space
        self.single_action_space = self.action_space = first.action_space
        self.max_episode_steps = first.max_episode_steps
        n = (os.cpu_count() or 1) if workers is None else workers
        n = min(n, num_envs)
        self._chunks = [list(range(i, num_envs, n)) for i in range(n)] if n > 1 else [list(range(num_envs))]
        # The calling thread steps the first chunk itself: one hand-off fewer per step.
        self._pool = ThreadPoolExecutor(n - 1, thread_name_prefix="coher-env") if n > 1 else None
        space = first.observation_space
        self._obs = {k: np.zeros((num_envs, *space[k].shape)) for k in ("observation", "achieved_goal", "desired_goal")}
        self._rew = np.zeros(num_envs, dtype=np.float32)
        self._term = np.zeros(num_envs, dtype=bool)
        self._trunc = np.zeros(num_envs, dtype=bool)
        self._infos: list[dict] = [{} for _ in range(num_envs)]

    # ------------------------------------------------------------------ stages
    @property
    def num_stages(self) -> int:
        return self.envs[0].num_stages

    @property
    def stage(self) -> int:
        return self.envs[0].stage

    def set_stage(self, index: int) -> None:
        """Switch every env to stage `index`; call reset() next."""
        for env in self.envs:
            env.set_stage(index)

    def compute_reward(self, achieved_goal, desired_goal, info=None):
        """Sparse reward, vectorised (the same function for every env)."""
        return self.envs[0].compute_reward(achieved_goal, desired_goal, info)

    # ------------------------------------------------------------------ stepping
    def _map(self, fn) -> None:
        """Call fn(i) for every env index, chunks in parallel (fn writes its own outputs)."""

        def run(chunk):
            for i in chunk:
                fn(i)

        if self._pool is None:
            run(range(self.num_envs))
            return
        futures = [self._pool.submit(run, c) for c in self._chunks[1:]]
        run(self._chunks[0])
        for f in futures:
            f.result()

    def _put(self, i: int, obs: dict) -> None:
        for k, buf in self._obs.items():
            buf[i] = obs[k]

    def _batch(self) -> dict[str, np.ndarray]:
        return {k: v.copy() for k, v in self._obs.items()}

    def reset(self, seed: int | list[int] | None = None, options: dict | list[dict] | None = None):
        """Reset all envs; seed s gives env i the seed s + i. Returns (obs, list of infos)."""
        seeds = seed if isinstance(seed, (list, tuple)) else [None if seed is None else seed + i for i in range(self.num_envs)]
        opts = options if isinstance(options, (list, tuple)) else [options] * self.num_envs
        if len(seeds) != self.num_envs or len(opts) != self.num_envs:
            raise ValueError(f"give one seed and one options entry per env ({self.num_envs})")

        def one(i):
            obs, self._infos[i] = self.envs[i].reset(seed=seeds[i], options=opts[i])
            self._put(i, obs)

        self._map(one)
        return self._batch(), list(self._infos)

    def step(self, actions):
        """actions (num_envs, 4) -> obs, rewards (n,), terminated (n,), truncated (n,), infos list."""
        actions = np.asarray(actions)
        if actions.shape != (self.num_envs, 4):
            raise ValueError(f"actions must have shape ({self.num_envs}, 4); got {actions.shape}")

        def one(i):
            obs, self._rew[i], self._term[i], self._trunc[i], self._infos[i] = self.envs[i].step(actions[i])
            self._put(i, obs)

        self._map(one)
        return self._batch(), self._rew.copy(), self._term.copy(), self._trunc.copy(), list(self._infos)

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
        for env in self.envs:
            env.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
