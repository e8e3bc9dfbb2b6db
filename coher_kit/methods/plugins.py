"""How HGG and CHER plug into the one trainer (coher_kit/train/trainer.py).

The trainer asks a goal plug-in for the reset options of each round's episodes (HGG: explore
towards matched intermediate goals) and tells it what the episodes achieved; it asks a batch
plug-in for each gradient batch (CHER: curriculum selection of relabelled transitions). The
default plug-ins do nothing special: env-sampled goals and the replay's own HER batches.
"""

from __future__ import annotations

from collections import deque
from typing import Callable

import gymnasium as gym
import numpy as np

from coher_kit.methods import cher as cher_lib
from coher_kit.methods import hgg as hgg_lib

ERR_NO_OPTIONS = ("method hgg needs an env whose reset accepts options 'goal' (and 'object_pos' when it has an "
                  "object), such as coher_kit.sim.StageEnv; {env} does not")


class TaskOptions(gym.Wrapper):
    """Per-copy reset options for vector envs and task sampling for HGG.

    A vector env passes one `options` to all copies; HGG needs one goal per copy, so the trainer
    sets `pending_options` on each copy (`vec.set_attr`) and the next reset uses them once.
    """

    pending_options: dict | None = None

    def reset(self, *, seed=None, options=None):
        if options is None and self.pending_options is not None:
            options, self.pending_options = dict(self.pending_options), None
            fallback = options.pop("fallback_goal", None)
            # A goal that touches an obstacle is refused by the env: the exploration noise can
            # move it there, and a cube pushed against a wall is within the env's 1 mm margin.
            # Then the achieved point itself, then the env's own goal for the same start.
            tries = [options, None if fallback is None else {**options, "goal": fallback},
                     {k: v for k, v in options.items() if k != "goal"}]
            for attempt in (t for t in tries if t is not None):
                try:
                    return self.env.reset(seed=seed, options=attempt)
                except ValueError:
                    if attempt is tries[-1]:
                        raise
        return self.env.reset(seed=seed, options=options)

    def sample_tasks(self, n: int) -> dict[str, np.ndarray]:
        """n fresh resets: initial observation, initial achieved goal and desired goal of each."""
        o, ag, g = [], [], []
        for _ in range(n):
            obs, _ = self.env.reset()
            o.append(obs["observation"])
            ag.append(obs["achieved_goal"])
            g.append(obs["desired_goal"])
        return {"obs": np.array(o), "ag": np.array(ag), "g": np.array(g)}

    def seed_tasks(self, seed: int) -> None:
        """Seed the resets that `sample_tasks` makes (HGG samples before the first training episode)."""
        self.env.reset(seed=seed)

    def accepts_task_options(self) -> bool:
        from coher_kit.sim.env import StageEnv  # the one env with forced object/goal resets

        return isinstance(self.env.unwrapped, StageEnv)

    def task_facts(self) -> dict:
        u = self.env.unwrapped
        return {"distance_threshold": float(getattr(u, "distance_threshold", 0.05)),
                "has_object": bool(getattr(u, "has_object", False))}


class HGGGoals:
    """HGG's goal generation for training episodes (see coher_kit.methods.hgg)."""

    def __init__(self, cfg: hgg_lib.HGGConfig, gamma: float, sample_tasks: Callable[[int], dict],
                 value_fn: Callable[[np.ndarray, np.ndarray], np.ndarray], facts: dict, rng: np.random.Generator):
        self.cfg, self.gamma, self.sample_tasks, self.value_fn, self.rng = cfg, gamma, sample_tasks, value_fn, rng
        self.noise = cfg.noise_xy_m if cfg.noise_xy_m is not None else facts["distance_threshold"]
        self.has_object = facts["has_object"]
        self.pool = hgg_lib.TrajectoryPool(cfg.pool_size)
        self.queue: deque[dict] = deque()
        # the original estimates the largest initial-to-desired distance over 1000 resets
        t = sample_tasks(1000)
        self.max_dis = float(np.max(np.linalg.norm(t["ag"] - t["g"], axis=1)))

    def _values(self, init_obs: np.ndarray, traj: np.ndarray) -> np.ndarray:
        return self.value_fn(np.repeat(init_obs[None], len(traj), axis=0), traj)

    def _new_cycle(self) -> None:
        t = self.sample_tasks(self.cfg.goals_per_cycle)
        goals = hgg_lib.select_goals(self.pool, self._values, t["ag"], t["g"], self.cfg, self.max_dis, self.gamma)
        noisy = hgg_lib.add_xy_noise(goals, self.noise, self.rng)
        for j in range(len(goals)):
            opt = {"goal": noisy[j].tolist(), "fallback_goal": goals[j].tolist()}
            if self.has_object:
                opt["object_pos"] = t["ag"][j][:2].tolist()  # the same initial state the goals were matched for
            self.queue.append(opt)

    def options(self, n: int) -> list[dict]:
        out = []
        while len(out) < n:
            if not self.queue:
                self._new_cycle()
            out.append(self.queue.popleft())
        return out

    def new_stage(self) -> None:
        """A stage shift: the goals still queued were matched for the old stage's tasks, so they
        are dropped; the next episodes get goals matched for the new stage's."""
        self.queue.clear()

    def observe(self, episodes: dict[str, np.ndarray]) -> None:
        for ag, obs in zip(episodes["ag"], episodes["obs"]):
            self.pool.admit(ag, obs[0], self.cfg.min_move_m)

    def state_dict(self) -> dict:
        return {"pool": self.pool.state(), "queue": list(self.queue), "max_dis": self.max_dis,
                "rng": self.rng.bit_generator.state}  # the goal noise continues where it stopped

    def load_state_dict(self, state: dict) -> None:
        self.pool.load(state["pool"])
        self.queue = deque(state["queue"])
        self.max_dis = float(state["max_dis"])
        if "rng" in state:  # checkpoints of older versions lack it: their noise restarts on resume
            self.rng.bit_generator.state = state["rng"]


class CHERBatches:
    """CHER's curriculum selection of each gradient batch (see coher_kit.methods.cher)."""

    def __init__(self, cfg: cher_lib.CHERConfig):
        self.cfg = cfg
        self.step = 0

    def sample(self, replay, rng: np.random.Generator):
        cand = replay.sample(self.cfg.candidates, rng)
        achieved = replay.ag[cand.episode, cand.t]  # achieved goal of each candidate transition
        idx = cher_lib.select(cand.g, achieved, self.cfg.selected, cher_lib.lambda_at(self.step, self.cfg),
                              rng, self.cfg.sub_size)
        self.step += 1
        return cand.take(idx)

    def state_dict(self) -> dict:
        return {"step": self.step}

    def load_state_dict(self, state: dict) -> None:
        self.step = int(state["step"])
