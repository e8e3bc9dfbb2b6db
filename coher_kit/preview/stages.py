"""Every stage of a curriculum as the goal env sets it up, converted for the viewer and exporters.

The scene of a stage is the env's own compiled model in the state of an episode start (robot
after Fetch's set-up, cube and goal drawn by the env's sampler), so what the author sees is what
training sees. Sampled tasks and rollouts also go through the env's public API (reset/step).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import mujoco
import numpy as np

from coher_kit.curriculum.models import Curriculum
from coher_kit.frames import FETCH_WORLD_FROM_TABLE_M
from coher_kit.preview import convert
from coher_kit.sim.env import StageEnv

SCENE_SEED = 0  # the episode whose start each stage shows (same file, same picture)


@dataclass(frozen=True, eq=False)
class StageScene:
    """One compiled stage: its MuJoCo model, a posed state, and the primitives to draw."""

    index: int
    name: str
    delta: float
    model: mujoco.MjModel
    data: mujoco.MjData
    prims: tuple[convert.Primitive, ...]
    obstacles: tuple[convert.ObstacleInfo, ...]
    cube_contact: str | None = None  # the cube's condim and friction in the compiled model
    table_origin_m: tuple[float, float, float] = FETCH_WORLD_FROM_TABLE_M  # table-top centre, world frame

    @property
    def title(self) -> str:
        return f"{self.index}: {self.name}"


def show_goal(env: StageEnv) -> None:
    """Put the target0 site at the env's goal, as Fetch's render callback does (world frame)."""
    m, d = env.model, env.data
    target = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "target0")
    offset = d.site_xpos[target] - m.site_pos[target]
    m.site_pos[target] = env.goal - offset
    mujoco.mj_forward(m, d)


def open_env(curriculum: Curriculum) -> StageEnv:
    """The goal env over every stage (compiled and set up once, as training uses it)."""
    return StageEnv(curriculum)


def build_stage(env: StageEnv, index: int, seed: int = SCENE_SEED) -> StageScene:
    """Stage `index` as the env starts an episode with `seed`: robot after Fetch's set-up, cube, goal."""
    env.set_stage(index)
    env.reset(seed=seed)
    show_goal(env)
    stage = env.curriculum.resolved_stages()[index]
    prims = tuple(convert.primitives(env.model, env.data, obstacle_names=[o.name for o in stage.obstacles]))
    return StageScene(
        index=index,
        name=stage.name,
        delta=float(stage.delta),
        model=env.model,
        data=copy.copy(env.data),  # a snapshot: later resets and rollouts move env.data
        prims=prims,
        obstacles=tuple(convert.obstacle_infos(list(prims), env.world_from_table_m)),
        cube_contact=_cube_contact(env.model),
        table_origin_m=env.world_from_table_m,
    )


def _cube_contact(model: mujoco.MjModel) -> str | None:
    if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "object0") < 0:
        return None  # reach: no cube
    g = model.geom("object0")
    return f"condim {int(g.condim[0])}, friction [{', '.join(f'{v:g}' for v in g.friction)}]"


def build_all(curriculum: Curriculum, env: StageEnv | None = None) -> list[StageScene]:
    """Every stage, in order (opens the env unless one is given)."""
    env = open_env(curriculum) if env is None else env
    return [build_stage(env, i) for i in range(env.num_stages)]


def sample_tasks(env: StageEnv, index: int, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """n (cube, goal) pairs as the env's own resets draw them: ((n, 3), (n, 3)), Fetch world, metres.

    For reach (no cube) the first array holds the gripper's start position n times.
    """
    env.set_stage(index)
    cubes, goals = np.zeros((n, 3)), np.zeros((n, 3))
    for k in range(n):
        obs, _ = env.reset(seed=seed + k)
        cubes[k] = obs["achieved_goal"] if env.has_object else env.initial_gripper_xpos
        goals[k] = obs["desired_goal"]
    return cubes, goals


def rollout(env: StageEnv, index: int, policy, seed: int, steps: int | None = None):
    """Play one episode; yields (step, info) after each env step with env.data at that state."""
    env.set_stage(index)
    obs, _ = env.reset(seed=seed)
    show_goal(env)
    for t in range(env.max_episode_steps if steps is None else steps):
        obs, _, terminated, truncated, info = env.step(np.asarray(policy.act(obs), dtype=float))
        yield t, info
        if terminated or truncated:
            return
