"""The environment interface the trainer needs, the task description, and vectorised rollouts.

The trainer talks to any gymnasium goal env with `set_stage(i)` and `num_stages` (the Fetch-style
curriculum env of `coher_kit.sim`, the toy env of `coher_kit.train.toy`, or a one-stage wrapper of
gymnasium-robotics' FetchReach). Rollouts run in `num_envs` copies: in worker processes
(gymnasium's AsyncVectorEnv) when more than one, so physics uses the other cores while the
learner works.
"""

from __future__ import annotations

import functools
import os
import signal
from dataclasses import dataclass
from typing import Any, Callable, Protocol, runtime_checkable

import numpy as np

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)  # each asks a training run to save and stop


@runtime_checkable
class StagedGoalEnv(Protocol):
    """A gymnasium goal env over the stages of a curriculum (Fetch semantics)."""

    num_stages: int

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]: ...

    def step(self, action: np.ndarray) -> tuple[dict, float, bool, bool, dict]: ...

    def compute_reward(self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any) -> np.ndarray: ...

    def set_stage(self, index: int) -> None: ...


@dataclass(frozen=True)
class TrainTask:
    """What the trainer needs to know about a curriculum.

    make_env: picklable zero-argument factory of a StagedGoalEnv (it runs in worker processes).
    episode_steps: T, steps per episode. stage_deltas: promotion threshold per stage.
    eval_every_episodes / test_rollouts: the curriculum's evaluation settings.
    energy_dt_s: control period used by energy-based prioritisation, seconds (Fetch: 0.04).
    kind: the curriculum's task, which picks a recipe's task values; robot: its robot, which picks
    the task's values for that robot.
    """

    name: str
    make_env: Callable[[], StagedGoalEnv]
    episode_steps: int
    stage_names: tuple[str, ...]
    stage_deltas: tuple[float, ...]
    eval_every_episodes: int = 50
    test_rollouts: int = 100
    energy_dt_s: float = 0.04
    kind: str | None = None  # the curriculum's task (push, pick_and_place, reach); None: not from a curriculum
    robot: str | None = None  # the curriculum's robot (fetch, panda); None: not from a curriculum

    @property
    def num_stages(self) -> int:
        return len(self.stage_deltas)


def _with_task_options(make_env: Callable[[], StagedGoalEnv]):
    from coher_kit.methods.plugins import TaskOptions  # per-copy reset options (HGG)

    return TaskOptions(make_env())


def ignore_stop_signals() -> None:
    """For the trainer's child processes (env workers, the collector). Ctrl-C (and a service
    manager's SIGTERM) goes to the whole process group; the trainer decides when to stop, asks its
    children for the envs' state for the checkpoint and closes them itself, so they must not die
    halfway through a step."""
    for sig in STOP_SIGNALS:
        signal.signal(sig, signal.SIG_IGN)


def _worker_env(make_env: Callable[[], StagedGoalEnv]) -> StagedGoalEnv:
    ignore_stop_signals()
    return _with_task_options(make_env)


def generator_of(state: dict) -> np.random.Generator:
    """A numpy Generator in the given bit-generator state."""
    gen = np.random.Generator(getattr(np.random, state["bit_generator"])())
    gen.bit_generator.state = state
    return gen


class LocalCopies:
    """Env copies in this process, stepped one after the other, with the part of gymnasium's
    `SyncVectorEnv` interface that `Rollouts` and the trainer use: `reset` (copy i gets seed + i),
    `step`, `call` / `get_attr` / `set_attr` on every copy, the single spaces and `close`.

    It leaves out what `Rollouts` never needs, which SyncVectorEnv does at every step: the
    autoreset bookkeeping (an episode here always starts with `reset` and never steps past its
    end), the merging of every info key and the deep copy of the batched observations (they are
    new arrays at every step here). That was 4-5% of an env step on push.yaml's stage 0 on a
    2-core EPYC (benchmarks/bench_overheads.py: 0.709 vs 0.743 ms). The
    observations, rewards and flags are the same values with the same dtypes (tested against
    SyncVectorEnv); the info dict holds the keys that every copy returned, as arrays.
    """

    def __init__(self, env_fns: list[Callable[[], Any]]):
        self.envs = [fn() for fn in env_fns]
        self.num_envs = len(self.envs)
        self.single_observation_space = self.envs[0].observation_space
        self.single_action_space = self.envs[0].action_space
        self._obs_dtypes = {k: space.dtype for k, space in self.single_observation_space.spaces.items()}

    def _batch(self, observations) -> dict[str, np.ndarray]:
        return {k: np.stack([o[k] for o in observations]).astype(dtype, copy=False) for k, dtype in self._obs_dtypes.items()}

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        seeds = ([None] * self.num_envs if seed is None else
                 [seed + i for i in range(self.num_envs)] if isinstance(seed, int) else list(seed))
        if len(seeds) != self.num_envs:
            raise ValueError(f"{len(seeds)} seeds for {self.num_envs} env copies")
        results = [env.reset(seed=s, options=options) for env, s in zip(self.envs, seeds)]
        return self._batch([r[0] for r in results]), self._infos([r[1] for r in results])

    def step(self, actions: np.ndarray):
        results = [env.step(a) for env, a in zip(self.envs, actions, strict=True)]
        obs, rewards, terminated, truncated, infos = zip(*results)
        return (self._batch(obs), np.array(rewards, dtype=np.float64), np.array(terminated, dtype=np.bool_),
                np.array(truncated, dtype=np.bool_), self._infos(infos))

    @staticmethod
    def _infos(infos) -> dict[str, np.ndarray]:
        keys = set(infos[0]).intersection(*infos[1:])
        return {k: np.array([info[k] for info in infos]) for k in infos[0] if k in keys}

    def call(self, name: str, *args, **kwargs) -> tuple:
        results = []
        for env in self.envs:
            attr = env.get_wrapper_attr(name)
            results.append(attr(*args, **kwargs) if callable(attr) else attr)
        return tuple(results)

    def get_attr(self, name: str) -> tuple:
        return self.call(name)

    def set_attr(self, name: str, values) -> None:
        if not isinstance(values, (list, tuple)):
            values = [values] * self.num_envs
        if len(values) != self.num_envs:
            raise ValueError(f"{len(values)} values of {name!r} for {self.num_envs} env copies")
        for env, value in zip(self.envs, values):
            env.set_wrapper_attr(name, value)

    def close(self) -> None:
        for env in self.envs:
            env.close()


class Rollouts:
    """`num_envs` copies of the env, stepped together. Episodes have exactly `episode_steps` steps."""

    def __init__(self, make_env: Callable[[], StagedGoalEnv], num_envs: int, episode_steps: int,
                 processes: bool | None = None):
        """processes: one worker process per copy (default when num_envs > 1) or all copies in
        this process, stepped one after the other (cheap for batched test rollouts)."""
        import gymnasium as gym

        self.num_envs = num_envs
        self.episode_steps = episode_steps
        if num_envs > 1 if processes is None else processes:
            fns = [functools.partial(_worker_env, make_env) for _ in range(num_envs)]
            # fork: workers start in milliseconds and need no importable __main__; they are made
            # before the learner's networks exist (torch.cuda.is_available() has run, which does
            # not initialise CUDA in this process) and never use torch themselves.
            import multiprocessing as mp

            context = "fork" if "fork" in mp.get_all_start_methods() else "spawn"
            self.vec = gym.vector.AsyncVectorEnv(fns, context=context)
        else:
            self.vec = LocalCopies([functools.partial(_with_task_options, make_env)] * num_envs)
        self._seed: int | None = None
        self._seeded = False

    def set_stage(self, index: int) -> None:
        self.vec.call("set_stage", index)

    def state_dict(self) -> dict:
        """Where the copies' reset streams stand: the seed of the next reset, or (once seeded and
        played) each copy's generator, so that a resumed run draws the tasks it would have drawn."""
        gens = self.vec.get_attr("np_random") if self._seeded else None
        return {"seed": self._seed, "seeded": self._seeded,
                "np_random": None if gens is None else [g.bit_generator.state for g in gens]}

    def load_state_dict(self, state: dict) -> None:
        """Continue the streams of `state_dict` (the same number of copies)."""
        gens = state["np_random"]
        if gens is not None and len(gens) != self.num_envs:
            raise ValueError(f"the saved reset streams are of {len(gens)} env copies, these are {self.num_envs}")
        self._seed, self._seeded = state["seed"], bool(state["seeded"])
        if gens is not None:
            self.vec.set_attr("np_random", [generator_of(g) for g in gens])

    def seed(self, seed: int) -> None:
        """Seed the next reset (copy i gets seed + i)."""
        self._seed = seed
        self._seeded = False

    def run(self, policy: Callable[[dict], np.ndarray], options: list[dict] | None = None) -> dict[str, np.ndarray]:
        """One episode in every copy. policy maps a batched dict observation to actions [n, a].

        options: one reset-options dict per copy (HGG's goals), used for this episode only.

        Returns obs [n, T+1, o], ag [n, T+1, g], g [n, T, g], actions [n, T, a] (float32) and
        success [n] (info["is_success"] after the last step).
        """
        T = self.episode_steps
        seed = None if self._seeded else self._seed
        if options is not None:
            self.vec.set_attr("pending_options", list(options))
        obs, _ = self.vec.reset(seed=seed)
        self._seeded = True
        o, ag, g, acts = [obs["observation"]], [obs["achieved_goal"]], [], []
        info: dict = {}
        for t in range(T):
            a = policy(obs)
            g.append(obs["desired_goal"])
            acts.append(a)
            obs, _, terminated, truncated, info = self.vec.step(a)
            o.append(obs["observation"])
            ag.append(obs["achieved_goal"])
            if t < T - 1 and np.any(terminated | truncated):
                raise RuntimeError(f"the env ended an episode after {t + 1} steps; the task says {T}")
        success = np.asarray(info.get("is_success", np.zeros(self.num_envs)), dtype=np.float64)
        f32 = np.float32
        return {
            "obs": np.stack(o, 1).astype(f32),
            "ag": np.stack(ag, 1).astype(f32),
            "g": np.stack(g, 1).astype(f32),
            "actions": np.stack(acts, 1).astype(f32),
            "success": success,
        }

    def close(self) -> None:
        self.vec.close()


# --- gymnasium-robotics FetchReach as a one-stage task (realism checks, benchmark vs SB3) ---------


def _patch_fetch_for_mujoco4() -> None:
    """gymnasium-robotics 1.4.2 compares mujoco enums with numpy ints, which fails under mujoco 4.

    Re-execute `gymnasium_robotics.utils.mujoco_utils` with the joint type cast to int (the fix of
    Gymnasium-Robotics PR #330, not released yet).
    """
    import inspect

    from gymnasium_robotics.utils import mujoco_utils

    if getattr(mujoco_utils, "_coher_kit_patched", False):
        return
    src = inspect.getsource(mujoco_utils)
    old = "joint_type = model.jnt_type[joint_id]"
    if old in src:
        exec(compile(src.replace(old, "joint_type = int(model.jnt_type[joint_id])"), mujoco_utils.__file__, "exec"), mujoco_utils.__dict__)
    mujoco_utils._coher_kit_patched = True


def _one_stage(env):
    """Wrap a goal env that has no stages as a one-stage StagedGoalEnv."""
    import gymnasium as gym

    class OneStage(gym.Wrapper):
        num_stages = 1

        def compute_reward(self, achieved_goal, desired_goal, info):
            return self.env.unwrapped.compute_reward(achieved_goal, desired_goal, info)

        def set_stage(self, index: int) -> None:
            if index != 0:
                raise ValueError(f"stage {index} out of range 0..0")

    return OneStage(env)


def make_fetch_reach(max_episode_steps: int = 50):
    import gymnasium as gym
    import gymnasium_robotics

    _patch_fetch_for_mujoco4()
    gym.register_envs(gymnasium_robotics)
    return _one_stage(gym.make("FetchReach-v4", max_episode_steps=max_episode_steps))


def fetch_reach_task(episode_steps: int = 50, delta: float = 0.9) -> TrainTask:
    return TrainTask(
        name="FetchReach-v4",
        make_env=functools.partial(make_fetch_reach, episode_steps),
        episode_steps=episode_steps,
        stage_names=("reach",),
        stage_deltas=(delta,),
    )


def make_toy(episode_steps: int = 25):
    from coher_kit.train.toy import PointGoalEnv

    return PointGoalEnv(episode_steps=episode_steps)


def toy_task(episode_steps: int = 25, delta: float = 0.9, eval_every: int = 10, test_rollouts: int = 20) -> TrainTask:
    """The 2-D point-mass task of `coher_kit.train.toy` (open square, then a wall)."""
    return TrainTask(
        name="toy-point",
        make_env=functools.partial(make_toy, episode_steps),
        episode_steps=episode_steps,
        stage_names=("open", "wall"),
        stage_deltas=(delta, delta),
        eval_every_episodes=eval_every,
        test_rollouts=test_rollouts,
        energy_dt_s=1.0,
    )


# --- a curriculum file (the Fetch-style env of coher_kit.sim) ----------------------------------


def make_stage_env(curriculum_path: str, render_mode: str | None = None):
    from coher_kit.sim.env import StageEnv

    return StageEnv(curriculum_path, render_mode=render_mode)


def curriculum_task(path: str | os.PathLike) -> TrainTask:
    """The task of a curriculum file (raises the loader's CurriculumError on a bad file)."""
    from coher_kit.curriculum.loader import load_curriculum

    cur = load_curriculum(path)
    stages = cur.resolved_stages()
    return TrainTask(
        name=cur.name,
        make_env=functools.partial(make_stage_env, str(path)),
        episode_steps=cur.episode_steps,
        stage_names=tuple(s.name for s in stages),
        stage_deltas=tuple(s.delta for s in stages),
        eval_every_episodes=cur.evaluation.every_episodes,
        test_rollouts=cur.evaluation.test_rollouts,
        energy_dt_s=0.04,  # Fetch control period: 20 substeps of 0.002 s
        kind=cur.task,
        robot=cur.robot,
    )
