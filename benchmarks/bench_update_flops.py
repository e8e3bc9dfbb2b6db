"""Where one DDPG update's time goes: its matrix products against this core's own matmul speed.

Run: python benchmarks/bench_update_flops.py [--rounds 10] [--out benchmarks/results/bench_update_flops.json]

The update is `DDPGAgent.update` with push's sizes (observation 25, goal 3, action 4), 3 x 256
actor and critic, batch 256, fp32, on the CPU. Its floating-point work is counted twice: from the
layer shapes (every forward product 2 * B * in * out, and the backward products the update asks
for) and by torch's profiler (`with_flops`); the two must agree before anything is timed.
Reference, in the same process and interleaved with the updates: a [256, 256] @ [256, 256] product
on one thread, the networks' big layer, as a measure of what one core of this machine does on
these shapes. Reported, medians over rounds:
* one-thread update time, and the share of it inside the products (profiler self time of
  aten::mm and aten::addmm);
* the products' rate (counted flops over their time) as a fraction of the reference rate: near 1
  means the update's products already run as fast as this core runs such products, and only
  overlap or less work per update can make training faster;
* the update on two threads (`parallel_grads`: actor and critic gradients side by side) as a
  speed-up over one thread, round by round;
* where torch has oneDNN, the same on `cpu_linear: onednn` (the products in oneDNN's kernels,
  `OneDNNMLP`), with oneDNN's own rate on the reference product, and the default kernels' update
  time over oneDNN's, round by round (`onednn_speedup_1thread`, `onednn_speedup_2threads`).
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from pathlib import Path

import numpy as np

from coher_kit.perf import random_batch, update_flops

REPO = Path(__file__).resolve().parents[1]

OBS, GOAL, ACT, BATCH, HIDDEN = 25, 3, 4, 256, (256, 256, 256)
MATMUL_OPS = ("aten::mm", "aten::addmm")


def counted_flops(batch: int = BATCH, obs: int = OBS, goal: int = GOAL, act: int = ACT, hidden=HIDDEN) -> int:
    """Matrix-product flops of one update, from the layer shapes (coher_kit.perf.update_flops)."""
    return update_flops(batch, obs, goal, act, tuple(hidden))


def _agent(parallel: bool, kernel: str = "blas"):
    import torch

    from coher_kit.train.config import TrainConfig
    from coher_kit.train.ddpg import DDPGAgent

    torch.manual_seed(0)
    return DDPGAgent(OBS, GOAL, ACT, TrainConfig(hidden_sizes=HIDDEN, batch_size=BATCH, parallel_grads=parallel,
                                                 cpu_linear=kernel), torch.device("cpu"))


def _batch(seed: int = 0):
    return random_batch(np.random.default_rng(seed), BATCH, OBS, GOAL, ACT)


def profiled(agent, batch, updates: int) -> dict:
    """Profiler flops per update and the share of the time inside the products (one thread)."""
    from torch.profiler import ProfilerActivity, profile

    with profile(activities=[ProfilerActivity.CPU], with_flops=True) as prof:
        for _ in range(updates):
            agent.update(batch, parallel=False)
    events = prof.key_averages()
    flops = sum(e.flops for e in events if e.key in MATMUL_OPS)
    matmul_us = sum(e.self_cpu_time_total for e in events if e.key in MATMUL_OPS)
    total_us = sum(e.self_cpu_time_total for e in events)
    return {"flops_per_update": flops // updates, "matmul_share": matmul_us / total_us,
            "matmul_ms_per_update": matmul_us / 1e3 / updates}


def reference_gflops(products: int, kernel: str = "blas") -> float:
    """One thread's rate on the networks' big layer: [256, 256] @ [256, 256] (kernel onednn: in
    oneDNN's inner product, as `cpu_linear: onednn` runs it)."""
    import torch

    from coher_kit.train.runtime.kernels import onednn_linear

    a, b = torch.randn(BATCH, 256), torch.randn(256, 256)
    t = time.perf_counter()
    for _ in range(products):
        if kernel == "blas":
            a @ b
        else:
            onednn_linear(a, b, None)
    return products * 2 * BATCH * 256 * 256 / (time.perf_counter() - t) / 1e9


def run(rounds: int, updates: int = 20, products: int = 400) -> dict:
    import torch

    from coher_kit.train.runtime.kernels import onednn_available

    torch.set_num_threads(1)
    onednn = onednn_available()
    agents = {"update_1thread_ms": _agent(False), "update_2threads_ms": _agent(True)}
    if onednn:
        agents.update({"update_1thread_onednn_ms": _agent(False, "onednn"),
                       "update_2threads_onednn_ms": _agent(True, "onednn")})
    batch = _batch()
    for agent in agents.values():
        agent.update_normalizer(batch)
    times = {**{k: [] for k in agents}, "reference_gflops": [], "matmul_gflops": [], "matmul_share": []}
    if onednn:
        times["reference_onednn_gflops"] = []
    one = agents["update_1thread_ms"]
    try:
        for agent in agents.values():  # warm-up: optimiser state, allocator, the gradient thread
            for _ in range(5):
                agent.update(batch)
        reference_gflops(products // 4)
        for _ in range(rounds):
            times["reference_gflops"].append(reference_gflops(products))
            if onednn:
                times["reference_onednn_gflops"].append(reference_gflops(products, "onednn"))
            for key, agent in agents.items():
                t = time.perf_counter()
                for _ in range(updates):
                    agent.update(batch)
                times[key].append((time.perf_counter() - t) / updates * 1e3)
            prof = profiled(one, batch, max(2, updates // 4))
            times["matmul_share"].append(prof["matmul_share"])
            times["matmul_gflops"].append(prof["flops_per_update"] / prof["matmul_ms_per_update"] / 1e6)
    finally:
        for agent in agents.values():
            agent.close()
    med = {k: statistics.median(v) for k, v in times.items()}

    def ratio(num: str, den: str) -> float:
        return statistics.median(a / b for a, b in zip(times[num], times[den]))

    out = {
        "rounds": times, "medians": med,
        "matmul_fraction_of_reference": statistics.median(
            m / r for m, r in zip(times["matmul_gflops"], times["reference_gflops"])),
        "two_threads_speedup": ratio("update_1thread_ms", "update_2threads_ms"),
    }
    if onednn:
        out["onednn_speedup_1thread"] = ratio("update_1thread_ms", "update_1thread_onednn_ms")
        out["onednn_speedup_2threads"] = ratio("update_2threads_ms", "update_2threads_onednn_ms")
    return out


def main(argv: list[str] | None = None) -> dict:
    from coher_kit._fs import write_atomic
    from coher_kit.train.rundir import library_versions, machine_info

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=10)
    ap.add_argument("--out", type=Path, default=REPO / "benchmarks" / "results" / "bench_update_flops.json")
    args = ap.parse_args(argv)
    if args.rounds < 1:
        ap.error("--rounds must be at least 1")
    import torch

    torch.set_num_threads(1)
    agent = _agent(False)
    try:
        agent.update_normalizer(_batch())
        profiler_flops = profiled(agent, _batch(), 1)["flops_per_update"]
    finally:
        agent.close()
    shapes_flops = counted_flops()
    if profiler_flops != shapes_flops:
        raise SystemExit(f"bench_update_flops: the profiler counts {profiler_flops} flops per update, "
                         f"the layer shapes {shapes_flops}: the update is not the one described")
    res = run(args.rounds)
    result = {"benchmark": "bench_update_flops", "flops_per_update": shapes_flops, "profiler_agrees": True,
              "workload": {"batch_size": BATCH, "hidden": list(HIDDEN), "obs": OBS, "goal": GOAL, "action": ACT,
                           "precision": "fp32"},
              **res, "machine": {"python": platform.python_version(), **machine_info()}, "versions": library_versions()}
    write_atomic(args.out, json.dumps(result, indent=2) + "\n")
    m = res["medians"]
    print(f"bench_update_flops: {shapes_flops / 1e6:.0f} Mflop per update; one thread {m['update_1thread_ms']:.2f} ms, "
          f"{m['matmul_share']:.0%} of it in matrix products at {m['matmul_gflops']:.0f} Gflop/s = "
          f"{res['matmul_fraction_of_reference']:.2f} of this core's {m['reference_gflops']:.0f} Gflop/s on a 256 x 256 "
          f"product; two threads {m['update_2threads_ms']:.2f} ms ({res['two_threads_speedup']:.2f}x)"
          + (f"; cpu_linear onednn (reference {m['reference_onednn_gflops']:.0f} Gflop/s): one thread "
             f"{m['update_1thread_onednn_ms']:.2f} ms ({res['onednn_speedup_1thread']:.2f}x), two threads "
             f"{m['update_2threads_onednn_ms']:.2f} ms ({res['onednn_speedup_2threads']:.2f}x)"
             if "onednn_speedup_1thread" in res else "")
          + f", median of {args.rounds} rounds -> {args.out}")
    return result


if __name__ == "__main__":
    main()
