"""Exploration around a still policy: how far the gripper goes and how often it moves the cube.

Run: python benchmarks/exploration_coverage.py [--episodes 300] [--colors 0,1]
     [--out benchmarks/results/exploration_coverage.json]

A diagnostic, not a speed benchmark. The policy's own action is 0 everywhere (an actor with zero
weights: tanh(0)), so every motion comes from the exploration of `TrainConfig` (random_eps 0.3
uniform actions, else N(0, noise_std 0.2) noise of colour `noise_color`), played through the
trainer's own `EpisodeActing` on stage 0 of the curriculum (push.yaml: the open table). Per colour
it reports the share of episodes in which the cube moved more than 0.5 cm from its start and the
median of the gripper's largest distance from its start. The env copy is seeded (123) and the
exploration generator (7) made anew for each colour, so every colour sees the same tasks.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from coher_kit._fs import write_atomic  # noqa: E402
from coher_kit.train.collector import EpisodeActing  # noqa: E402
from coher_kit.train.config import TrainConfig  # noqa: E402
from coher_kit.train.ddpg import PolicySnapshot  # noqa: E402
from coher_kit.train.envs import Rollouts, curriculum_task  # noqa: E402
from coher_kit.train.rundir import library_versions, machine_info  # noqa: E402


def coverage(curriculum: Path, episodes: int, colors: list[float]) -> dict:
    task = curriculum_task(curriculum)
    roll = Rollouts(task.make_env, 1, task.episode_steps, processes=False)
    try:
        space = roll.vec.single_observation_space
        in_dim = space["observation"].shape[0] + space["desired_goal"].shape[0]
        out = {}
        for color in colors:
            cfg = TrainConfig(noise_color=color)
            still = PolicySnapshot.blank(in_dim, roll.vec.single_action_space.shape[0], cfg)
            for p in still.actor.parameters():
                p.data.zero_()
            roll.seed(123)  # every colour on the same tasks
            rng = np.random.default_rng(7)
            moved, reach = [], []
            for _ in range(episodes):
                ep = roll.run(EpisodeActing(still, rng, True, False, task.episode_steps))
                ag, grip = ep["ag"][0], ep["obs"][0][:, 0:3]
                moved.append(float(np.max(np.linalg.norm(ag - ag[0], axis=-1))))
                reach.append(float(np.max(np.linalg.norm(grip - grip[0], axis=-1))))
            out[str(color)] = {"episodes": episodes, "cube_moved_share": float(np.mean(np.array(moved) > 0.005)),
                               "gripper_excursion_median_m": float(np.median(reach))}
        return out
    finally:
        roll.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--curriculum", type=Path, default=REPO / "curricula" / "push.yaml")
    ap.add_argument("--episodes", type=int, default=300)
    ap.add_argument("--colors", default="0,1")
    ap.add_argument("--out", type=Path, default=REPO / "benchmarks" / "results" / "exploration_coverage.json")
    args = ap.parse_args()
    colors = [float(c) for c in args.colors.split(",")]
    res = coverage(args.curriculum, args.episodes, colors)
    doc = {"benchmark": "exploration_coverage", "curriculum": str(args.curriculum.resolve().relative_to(REPO))
           if args.curriculum.resolve().is_relative_to(REPO) else args.curriculum.name,
           "stage": 0, "colors": res, "versions": library_versions(), "machine": machine_info("cpu")}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(args.out, json.dumps(doc, indent=1) + "\n")
    print("exploration_coverage: " + "; ".join(
        f"noise_color {c}: cube moved in {v['cube_moved_share']:.1%} of {v['episodes']} episodes, "
        f"gripper excursion median {v['gripper_excursion_median_m']:.3f} m" for c, v in res.items()))


if __name__ == "__main__":
    main()
