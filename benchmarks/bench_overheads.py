"""Per-call overheads the trainer cuts, each timed against the code it replaced, in one process.

Run: python benchmarks/bench_overheads.py [--rounds 10] [--out benchmarks/results/bench_overheads.json]

Each pair computes the same numbers (checked here before anything is timed) and differs only in
Python-side work around the same kernels:
* adam: `DDPGAgent.update` (3 x 256 actor and critic, batch 256, push's sizes, one torch thread) with
  `FusedAdamStep` against torch's own `Adam.step` (fused), in ms per update.
* linear: `MLP.forward` applying `F.linear` against calling each `nn.Linear` module (the forward
  before commit 3969282, 2026-12-17), for an explorative batch-of-one act (us, what the collector
  does every env step) and for an update (ms).
* env_copies: `LocalCopies` against gymnasium's `SyncVectorEnv`, one copy of push.yaml's stage 0,
  random actions, resets between episodes not timed (ms per env step).
Every round times every variant in alternating blocks; a round's ratio is old time / new time
(above 1: the new code is faster) and the median over rounds is reported, so a shared machine's
changing load mostly cancels. CPU only.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import itertools
import json
import platform
import statistics
import time
from pathlib import Path

import numpy as np

from coher_kit.perf import random_batch

REPO = Path(__file__).resolve().parents[1]

CURRICULUM = REPO / "curricula" / "push.yaml"
OBS, GOAL, ACT, BATCH = 25, 3, 4, 256
UNITS = {"adam": "ms", "linear_act": "us", "linear_update": "ms", "env_copies": "ms"}  # per update / act / env step


def module_call_forward(self, x, frozen=False):
    """MLP.forward before commit 3969282 (2026-12-17): every linear layer called as a module.
    `frozen` (added in 1d6eac8, 2026-12-24) is ignored: the actor's loss asks autograd for the
    actor's gradients only, which leaves the critic's weight gradients out either way, so the work
    and the numbers are the same."""
    from torch import nn

    for layer in self:
        x = x.relu_() if isinstance(layer, nn.ReLU) else layer(x)
    return x


@contextlib.contextmanager
def module_call_forwards():
    """MLP.forward is the module-call one inside the block, and the library's again after it."""
    from coher_kit.train import networks

    new_forward = networks.MLP.forward
    networks.MLP.forward = module_call_forward
    try:
        yield
    finally:
        networks.MLP.forward = new_forward


class _TorchStep:
    """torch's own optimiser step, in FusedAdamStep's place."""

    def __init__(self, opt):
        self.opt = opt

    def step(self) -> None:
        self.opt.step()


def _agent(seed: int = 0):
    import torch

    from coher_kit.train.config import TrainConfig
    from coher_kit.train.ddpg import DDPGAgent

    torch.manual_seed(seed)
    return DDPGAgent(OBS, GOAL, ACT, TrainConfig(), torch.device("cpu"))


def _batches(n: int, seed: int = 0) -> list:
    rng = np.random.default_rng(seed)
    return [random_batch(rng, BATCH, OBS, GOAL, ACT) for _ in range(n)]


def _use_torch_steps(agent) -> None:
    agent._actor_step, agent._critic_step = _TorchStep(agent.actor_opt), _TorchStep(agent.critic_opt)


def _timed(fn, n: int) -> float:
    t = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t) / n


def same_numbers() -> dict[str, bool]:
    """Each pair's results compared bit for bit (weights after updates, actions, observations)."""
    import gymnasium as gym
    import torch

    from coher_kit.train.envs import LocalCopies, _with_task_options, curriculum_task

    out = {}
    fast, slow = _agent(), _agent()
    _use_torch_steps(slow)
    for b in _batches(5):
        fast.update(b, parallel=False)
        slow.update(b, parallel=False)
    out["adam"] = all(torch.equal(p, q) for net in ("actor", "critic")
                      for p, q in zip(getattr(fast, net).parameters(), getattr(slow, net).parameters()))
    x = torch.randn(3, OBS + GOAL)
    with torch.no_grad():
        a_new = fast.actor(x)
        with module_call_forwards():
            a_old = fast.actor(x)
    out["linear"] = bool(torch.equal(a_new, a_old))
    fns = [functools.partial(_with_task_options, curriculum_task(CURRICULUM).make_env)]
    ours, ref = LocalCopies(fns), gym.vector.SyncVectorEnv(fns)
    try:
        o1, o2 = ours.reset(seed=0)[0], ref.reset(seed=0)[0]
        equal = all(np.array_equal(o1[k], o2[k]) for k in o1)
        for a in np.random.default_rng(0).uniform(-1, 1, (50, 1, ACT)).astype(np.float32):
            o1, o2 = ours.step(a)[0], ref.step(a)[0]
            equal = equal and all(np.array_equal(o1[k], o2[k]) and o1[k].dtype == o2[k].dtype for k in o1)
        out["env_copies"] = bool(equal)
    finally:
        ours.close()
        ref.close()
    return out


def run(rounds: int, updates: int = 10, acts: int = 300, steps: int = 100) -> dict:
    import gymnasium as gym
    import torch

    from coher_kit.train.envs import LocalCopies, _with_task_options, curriculum_task

    torch.set_num_threads(1)
    agent = _agent()
    fused = (agent._actor_step, agent._critic_step)
    batches = _batches(updates)
    rng = np.random.default_rng(1)
    o, g = rng.normal(size=(1, OBS)), rng.normal(size=(1, GOAL))
    fns = [functools.partial(_with_task_options, curriculum_task(CURRICULUM).make_env)]
    vecs = {"new": LocalCopies(fns), "old": gym.vector.SyncVectorEnv(fns)}
    env_actions = np.random.default_rng(2).uniform(-1, 1, (steps, 1, ACT)).astype(np.float32)
    resets = itertools.count()

    def updates_block():
        for b in batches:
            agent.update(b, parallel=False)

    def env_block(vec):
        vec.reset(seed=next(resets))
        t = time.perf_counter()
        for a in env_actions:
            vec.step(a)
        return (time.perf_counter() - t) / steps

    times = {f"{name}_{side}_{unit}": [] for name, unit in UNITS.items() for side in ("new", "old")}
    updates_block()  # warm-up: optimiser state, allocator, caches
    try:
        for _ in range(rounds):
            for side in ("new", "old"):
                if side == "new":
                    agent._actor_step, agent._critic_step = fused
                else:
                    _use_torch_steps(agent)
                times[f"adam_{side}_ms"].append(_timed(updates_block, 1) / updates * 1e3)
            agent._actor_step, agent._critic_step = fused
            for side in ("new", "old"):
                with module_call_forwards() if side == "old" else contextlib.nullcontext():
                    times[f"linear_act_{side}_us"].append(
                        _timed(lambda: agent.act(o, g, rng, explore=True), acts) * 1e6)
                    times[f"linear_update_{side}_ms"].append(_timed(updates_block, 1) / updates * 1e3)
            for side in ("new", "old"):
                times[f"env_copies_{side}_ms"].append(env_block(vecs[side]) * 1e3)
    finally:
        for v in vecs.values():
            v.close()
        agent.close()

    ratios = {name: statistics.median(old / new for old, new in zip(times[f"{name}_old_{unit}"], times[f"{name}_new_{unit}"]))
              for name, unit in UNITS.items()}
    return {"rounds": times, "medians": {k: statistics.median(v) for k, v in times.items()},
            "speedup_old_over_new": ratios}


def main(argv: list[str] | None = None) -> dict:
    from coher_kit._fs import write_atomic
    from coher_kit.train.rundir import library_versions, machine_info

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=10)
    ap.add_argument("--out", type=Path, default=REPO / "benchmarks" / "results" / "bench_overheads.json")
    args = ap.parse_args(argv)
    if args.rounds < 1:
        ap.error("--rounds must be at least 1")
    same = same_numbers()
    if not all(same.values()):
        raise SystemExit(f"bench_overheads: a pair gave different numbers: {same}")
    res = run(args.rounds)
    result = {"benchmark": "bench_overheads", "same_numbers": same, **res,
              "machine": {"python": platform.python_version(), **machine_info()}, "versions": library_versions()}
    write_atomic(args.out, json.dumps(result, indent=2) + "\n")
    m, s = res["medians"], res["speedup_old_over_new"]
    print(f"bench_overheads: old/new, median of {args.rounds} rounds: Adam step {s['adam']:.3f}x "
          f"({m['adam_old_ms']:.2f} vs {m['adam_new_ms']:.2f} ms/update) | F.linear act {s['linear_act']:.3f}x "
          f"({m['linear_act_old_us']:.0f} vs {m['linear_act_new_us']:.0f} us), update {s['linear_update']:.3f}x | "
          f"LocalCopies {s['env_copies']:.3f}x ({m['env_copies_old_ms']:.3f} vs {m['env_copies_new_ms']:.3f} ms/step); "
          f"same numbers: {all(same.values())} -> {args.out}")
    return result


if __name__ == "__main__":
    main()
