"""How the critics of a run's checkpoints rate the actors of its checkpoints, on the tasks each actor
plays: does a later critic prefer a later actor that does worse?

Run: python scripts/critic_ratings.py RUN --checkpoints 1800,7385,8228 [--stage 3] [--episodes 20]
                                      [--seed 777] [--steps 50]

For each checkpoint's actor P (a checkpoint: its episode number or its name, ckpt_000001800), plays
`--episodes` deterministic rollouts on the stage (the first reset seeded with --seed, as `coher-kit
evaluate` does, so every P plays the same tasks) and reports its success and the discounted return
it got over the first --steps steps of each episode (the training reward: -1 unless the cube is
within reward_threshold_scale times the success radius of the goal; mean over those steps of the
return from each step to the episode's end). Then, on P's states of those steps, every critic C's
mean Q(s, pi_A(s)) for every actor A, each network with its own checkpoint's normaliser and Q
clipped to the return range as in training. A row of C that ranks the actors unlike their success
says the critic misleads the actor. Prints one Markdown table per P and JSON on the last line.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch

from coher_kit.sim.compiler import CompileError
from coher_kit.train.api import run_stage_env  # the env `coher-kit evaluate` plays on
from coher_kit.train.config import TrainConfig
from coher_kit.train.ddpg import DDPGAgent


def checkpoint_dir(run: Path, name: str) -> Path:
    """A checkpoint folder from its episode number or its name (ValueError naming what is missing)."""
    folder = run / "checkpoints" / (f"ckpt_{int(name):09d}" if name.isdigit() else name)
    if not (folder / "state.pt").is_file():
        have = sorted(p.name for p in (run / "checkpoints").glob("ckpt_*")) if (run / "checkpoints").is_dir() else []
        raise ValueError(f"--checkpoints: no checkpoint '{name}' in {run / 'checkpoints'} (there: {', '.join(have) or 'none'})")
    return folder


def load_agent(folder: Path) -> tuple[DDPGAgent, TrainConfig]:
    """The learner of a checkpoint (actor, critic, normaliser) on the CPU."""
    state = torch.load(folder / "state.pt", map_location="cpu", weights_only=False)
    try:
        cfg = TrainConfig(**state["config"])
        obs_dim, goal_dim, act_dim = state["obs_dims"]
        agent = DDPGAgent(obs_dim, goal_dim, act_dim, cfg, torch.device("cpu"))
        agent.load_state_dict(state["agent"])
    except (KeyError, TypeError, ValueError, RuntimeError) as e:  # pydantic's ValidationError is a ValueError
        raise ValueError(f"--checkpoints: {folder}: not a checkpoint this version reads "
                         f"({type(e).__name__}: {str(e).splitlines()[0]})") from None
    return agent, cfg


@torch.no_grad()
def rating(critic: DDPGAgent, actor: DDPGAgent, o: np.ndarray, g: np.ndarray) -> float:
    """Mean over the states of critic's Q(s, actor's action), clipped to the return range."""
    a = torch.as_tensor(actor.act(o, g))
    q = critic.critic(critic._input(o, g), a).float().clamp(critic.clip_low, critic.clip_high)
    return float(q.mean())


def discounted_from_each_step(r: np.ndarray, gamma: float) -> np.ndarray:
    """[T] returns sum_j gamma^j r[t + j] to the episode's end, for every step t."""
    out, acc = np.empty(len(r)), 0.0
    for t in range(len(r) - 1, -1, -1):
        acc = r[t] + gamma * acc
        out[t] = acc
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--checkpoints", required=True, help="comma-separated episode numbers or checkpoint names")
    ap.add_argument("--stage", type=int, default=3)
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--seed", type=int, default=777)
    ap.add_argument("--steps", type=int, default=50, help="the first steps of each episode that are rated")
    args = ap.parse_args(argv)
    names = [n.strip() for n in args.checkpoints.split(",") if n.strip()]
    if args.episodes < 1 or args.steps < 1 or not names:
        print("error: --episodes and --steps must be at least 1 and --checkpoints must name one", file=sys.stderr)
        return 2
    if len(set(names)) < len(names):
        print(f"error: --checkpoints: '{next(n for n in names if names.count(n) > 1)}' is named twice", file=sys.stderr)
        return 2
    torch.set_num_threads(1)
    try:
        agents = {n: load_agent(checkpoint_dir(args.run, n)) for n in names}
        env = run_stage_env(args.run, args.stage)
    except CompileError as e:  # a stage the curriculum lacks
        print(f"error: --stage: {e}", file=sys.stderr)
        return 2
    except ValueError as e:  # a missing checkpoint, or one this version cannot read
        print(f"error: {e}", file=sys.stderr)
        return 2
    try:
        steps = min(args.steps, env.max_episode_steps)
        result = {"run": str(args.run), "stage": args.stage, "episodes": args.episodes, "seed": args.seed,
                  "steps": steps, "actors": {}}
        for p in names:
            actor, cfg = agents[p]
            radius = env.unwrapped.distance_threshold * cfg.reward_threshold_scale
            successes, returns, ratings = 0, [], {c: {a: [] for a in names} for c in names}
            for k in range(args.episodes):
                obs, _ = env.reset(seed=args.seed if k == 0 else None)
                o, g, achieved, info = [], [], [], {}
                for _ in range(env.max_episode_steps):
                    o.append(obs["observation"])
                    g.append(obs["desired_goal"])
                    action = actor.act(obs["observation"][None], obs["desired_goal"][None])[0]
                    obs, _, _, _, info = env.step(action)
                    achieved.append(obs["achieved_goal"])
                successes += bool(info["is_success"])
                r = -(np.linalg.norm(np.array(achieved) - np.array(g), axis=-1) > radius).astype(float)
                returns.append(float(discounted_from_each_step(r, cfg.gamma)[:steps].mean()))
                o_k, g_k = np.array(o[:steps]), np.array(g[:steps])
                for c in names:
                    for a in names:
                        ratings[c][a].append(rating(agents[c][0], agents[a][0], o_k, g_k))
            row = {"success": successes / args.episodes, "observed_return": float(np.mean(returns)),
                   "critics": {c: {a: float(np.mean(v)) for a, v in ratings[c].items()} for c in names}}
            result["actors"][p] = row
            print(f"\nactor {p}: success {successes}/{args.episodes}, observed return {row['observed_return']:.2f} "
                  f"(first {steps} steps)\n")
            print("| critic | " + " | ".join(f"actor {a}" for a in names) + " |")
            print("|---|" + "---|" * len(names))
            for c in names:
                print(f"| {c} | " + " | ".join(f"{row['critics'][c][a]:.2f}" for a in names) + " |")
    finally:
        env.close()
        for agent, _ in agents.values():
            agent.close()  # a bf16 checkpoint's process-wide matmul setting is restored
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
