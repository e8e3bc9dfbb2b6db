"""Measuring where a run's time goes: processes' CPU time, one update's matrix-product flops and
the least wall time a workload of such products can take. Used by the benchmarks in
`benchmarks/` (bench_train, bench_update_flops); nothing here changes how anything trains."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Callable


def cpu_seconds(pid: int) -> float | None:
    """User + system CPU time of a process, all its threads, from /proc (None where there is no
    /proc entry: another OS, or a process that has exited)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime, stime (fields 14, 15)


def cpu_total(pids: list[int]) -> float | None:
    """The processes' CPU time together (None when one of them has none)."""
    times = [cpu_seconds(p) for p in pids]
    return None if None in times else sum(times)


def cpu_meter(pids: list[int]) -> Callable[[], float | None]:
    """Starts counting the processes' CPU time; the returned function gives what they used since."""
    start = cpu_total(pids)

    def used() -> float | None:
        end = cpu_total(pids)
        return None if start is None or end is None else end - start

    return used


def update_flops(batch: int, obs: int, goal: int, act: int, hidden: tuple[int, ...]) -> int:
    """Matrix-product flops of one DDPG update (2 per multiply-add), from the layer shapes.

    Forward: the target actor and critic on o2, the critic on (o, a), the actor on o and the critic
    on (o, pi): 2 actor and 3 critic passes. Backward: the critic loss needs the critic's weight
    gradients and its input gradients except at the first layer (its input is data); the actor
    loss needs the critic's input gradients at every layer (pi enters the first one), then the
    actor's weight gradients and its input gradients except at the first layer.
    `benchmarks/bench_update_flops.py` checks this count against torch's profiler.
    """
    x = obs + goal
    actor = list(zip([x, *hidden], [*hidden, act]))
    critic = list(zip([x + act, *hidden], [*hidden, 1]))

    def prod(layers):  # one product of every layer's shape
        return sum(2 * batch * i * o for i, o in layers)

    forward = 2 * prod(actor) + 3 * prod(critic)
    critic_loss = prod(critic) + prod(critic[1:])  # weight grads + input grads above the first layer
    actor_loss = prod(critic) + prod(actor) + prod(actor[1:])
    return forward + critic_loss + actor_loss


def products_floor_s(updates: int, flops_per_update: int, collector_cpu_s: float, gflops: float, cores: int) -> float:
    """The least wall time of a workload for any learner doing `updates` updates' matrix products
    at `gflops` per core (nothing else: no autograd, no elementwise work, no replay sampling)
    while its episodes cost `collector_cpu_s` of CPU, all spread evenly over `cores`."""
    return (updates * flops_per_update / (gflops * 1e9) + collector_cpu_s) / cores


def random_batch(rng, n: int, obs: int, goal: int, act: int, gamma: float = 0.98):
    """A 1-step replay batch of n random transitions (reward -1), for timing updates on data of
    the right shapes: a `ReplaySamples` whose bookkeeping fields are placeholders."""
    import numpy as np

    from coher_kit.train.replay import ReplaySamples

    o2 = rng.normal(size=(n, obs)).astype(np.float32)
    reward = -np.ones(n, np.float32)
    idx = np.zeros(n, np.int64)
    return ReplaySamples(o=rng.normal(size=(n, obs)).astype(np.float32), g=rng.normal(size=(n, goal)).astype(np.float32),
                         a=rng.uniform(-1, 1, (n, act)).astype(np.float32), r=reward, o2=o2,
                         discount=np.full(n, gamma, np.float32), steps=np.ones(n, np.int64), r1=reward, o_next=o2,
                         ag2=np.zeros((n, goal), np.float32), episode=idx, t=idx, future=idx + 1, her=idx > 0)
