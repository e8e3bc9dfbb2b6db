"""Scripted pick-and-place demonstrations for learning from demonstrations (Nair et al. 2018).

Nair et al., "Overcoming Exploration in Reinforcement Learning with Demonstrations" (ICRA 2018)
taught DDPG + HER to pick, place and stack from a few demonstrations: the demonstrations stay in a
buffer of their own, every gradient batch takes a share of its transitions from it (relabelled by
HER like the rest), and the actor gets a behaviour-cloning loss on those transitions wherever the
critic rates the demonstrated action above the actor's (the Q-filter). The OpenAI baselines HER
code implements it with 100 demonstrations, 128 of each 1,024-transition batch, and the loss
weights 0.001 (-Q) and 0.0078 (summed squared action error); the trainer's `demo_*` and
`bc_weight` settings follow it (coher_kit/train/ddpg.py).

The demonstrations here are played by `ScriptedPickAndPlace` (above the cube with open fingers,
down, close, carry to the goal) on the curriculum's first stage with its obstacles removed (the
env's difficulty 0: the script carries in a straight line), with the env's own tasks drawn from
(seed, 7), before training starts. They are a function of (curriculum, seed, number) alone,
so a resumed run plays them again instead of storing them. Only the episodes that end at their
goal are kept, as recorded demonstrations would be.
"""

from __future__ import annotations

import numpy as np

from coher_kit.train.envs import Rollouts, TrainTask

TOO_FEW = ("demo_episodes: the scripted pick-and-place reached its goal in {ok} of {tries} episodes on stage "
           "'{stage}' of {task} (its obstacles removed), fewer than the {n} asked for; --set demo_episodes=0 trains "
           "without demonstrations")
TRIES_PER_DEMO = 3  # at most this many scripted episodes per demonstration asked for
GIVE_UP_AFTER = 20  # ... and none at all once this many in a row failed at the start


class ScriptedPickAndPlace:
    """Above the cube with the fingers open, down to it, close, then carry it to the goal (lifting it
    on the way), in Fetch actions: 5 cm per unit of the first three, the fourth the fingers'
    command. One instance per episode and env copy; `act` takes one dict observation."""

    HOVER_M = 0.08  # height above the cube of the first waypoint
    CLOSE_STEPS = 6  # steps the fingers close before the carry starts

    def __init__(self):
        self.phase, self.closed_for = "above", 0

    def act(self, obs: dict) -> np.ndarray:
        o = obs["observation"]
        grip, cube, goal = o[:3], o[3:6], obs["desired_goal"]
        if self.phase == "above":
            target, g = cube + (0.0, 0.0, self.HOVER_M), 1.0
            if np.linalg.norm(grip[:2] - cube[:2]) < 0.01 and abs(grip[2] - target[2]) < 0.02:
                self.phase = "down"
        elif self.phase == "down":
            target, g = cube, 1.0
            if np.linalg.norm(grip - cube) < 0.01:
                self.phase = "close"
        elif self.phase == "close":
            target, g = cube, -1.0
            self.closed_for += 1
            if self.closed_for >= self.CLOSE_STEPS:
                self.phase = "carry"
        else:
            target, g = goal, -1.0
        return np.array([*np.clip((target - grip) / 0.05, -1.0, 1.0), g], dtype=np.float32)


class _Batched:
    """One scripted controller per env copy, for `Rollouts.run` (batched observations)."""

    def __init__(self, n: int):
        self.scripts = [ScriptedPickAndPlace() for _ in range(n)]

    def __call__(self, obs: dict) -> np.ndarray:
        return np.stack([s.act({k: v[i] for k, v in obs.items()}) for i, s in enumerate(self.scripts)])


def record_demonstrations(task: TrainTask, n: int, seed: int, stage: int = 0) -> dict[str, np.ndarray]:
    """n successful scripted episodes on `stage` of the task without its obstacles (where the env can
    remove them: `set_difficulty(0)`), tasks drawn from (seed, 7).

    Returns obs [n, T+1, o], ag [n, T+1, g], g [n, T, g], actions [n, T, a] (float32, as
    `Rollouts.run`) and tries (the episodes played). Raises ValueError when fewer than n of
    TRIES_PER_DEMO * n episodes succeed (a task the script cannot solve: an obstacle in the way, a
    blocked gripper)."""
    roll = Rollouts(task.make_env, 1, task.episode_steps, processes=False)
    try:
        roll.set_stage(stage)
        if callable(getattr(roll.vec.envs[0].unwrapped, "set_difficulty", None)):
            roll.vec.call("set_difficulty", 0.0)
        roll.seed(int(np.random.SeedSequence([seed, 7]).generate_state(1)[0]))
        kept: list[dict[str, np.ndarray]] = []
        tries = 0
        while len(kept) < n and tries < TRIES_PER_DEMO * n and (kept or tries < GIVE_UP_AFTER):
            ep = roll.run(_Batched(1))
            tries += 1
            if ep["success"][0] > 0:
                kept.append(ep)
    finally:
        roll.close()
    if len(kept) < n:
        raise ValueError(TOO_FEW.format(ok=len(kept), tries=tries, stage=task.stage_names[stage], task=task.name, n=n))
    out = {k: np.concatenate([ep[k] for ep in kept]) for k in ("obs", "ag", "g", "actions")}
    out["tries"] = np.array(tries)
    return out
