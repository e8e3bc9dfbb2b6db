"""A tiny 2-D goal environment for fast trainer tests: a point mass reaching goals, two stages.

Stage 0 is an open square; stage 1 adds a wall between the start area and the goal area that the
point has to go around. Same API as the Fetch-style env (dict observation, vectorised
`compute_reward`, `info["is_success"]`, `set_stage`), learns in seconds on a CPU.
Units are arbitrary "metres"; the square is [-1, 1]^2.
"""

from __future__ import annotations

import numpy as np
import gymnasium as gym
from gymnasium import spaces

STEP_SIZE = 0.1  # displacement per unit action
WALL_X = 0.0  # stage 1: wall along x = WALL_X ...
WALL_HALF_LENGTH = 0.35  # ... for |y| <= this


class PointGoalEnv(gym.Env):
    """Point mass in [-1, 1]^2. Action in [-1, 1]^2 moves it by STEP_SIZE * action."""

    metadata = {"render_modes": []}

    def __init__(self, episode_steps: int = 25, distance_threshold: float = 0.1, stage: int = 0):
        self.episode_steps = episode_steps
        self.distance_threshold = distance_threshold
        self.num_stages = 2
        self.stage = stage
        box2 = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float64)
        self.observation_space = spaces.Dict(observation=box2, achieved_goal=box2, desired_goal=box2)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self._pos = np.zeros(2)
        self._goal = np.zeros(2)
        self._t = 0

    def set_stage(self, index: int) -> None:
        if not 0 <= index < self.num_stages:
            raise ValueError(f"stage {index} out of range 0..{self.num_stages - 1}")
        self.stage = int(index)

    def _obs(self) -> dict[str, np.ndarray]:
        return {"observation": self._pos.copy(), "achieved_goal": self._pos.copy(), "desired_goal": self._goal.copy()}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._pos = np.array([self.np_random.uniform(-0.8, -0.5), self.np_random.uniform(-0.3, 0.3)])
        self._goal = np.array([self.np_random.uniform(0.4, 0.8), self.np_random.uniform(-0.3, 0.3)])
        self._t = 0
        return self._obs(), {}

    def _blocked(self, old: np.ndarray, new: np.ndarray) -> bool:
        if self.stage == 0 or (old[0] - WALL_X) * (new[0] - WALL_X) > 0:
            return False
        # y where the segment crosses the wall line
        f = (WALL_X - old[0]) / (new[0] - old[0]) if new[0] != old[0] else 0.0
        return abs(old[1] + f * (new[1] - old[1])) <= WALL_HALF_LENGTH

    def step(self, action):
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        new = np.clip(self._pos + STEP_SIZE * a, -1.0, 1.0)
        if self._blocked(self._pos, new):
            new[0] = self._pos[0]  # slide along the wall
        self._pos = new
        self._t += 1
        d = float(np.linalg.norm(self._pos - self._goal))
        info = {"is_success": float(d < self.distance_threshold)}
        reward = float(self.compute_reward(self._pos, self._goal, info))
        return self._obs(), reward, False, self._t >= self.episode_steps, info

    def compute_reward(self, achieved_goal, desired_goal, info):
        d = np.linalg.norm(np.asarray(achieved_goal) - np.asarray(desired_goal), axis=-1)
        return -(d > self.distance_threshold).astype(np.float32)
