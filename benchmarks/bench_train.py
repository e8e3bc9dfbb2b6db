"""Training throughput: coher-kit's trainer vs Stable-Baselines3 DDPG+HER at equal work.

Run: python benchmarks/bench_train.py [--curriculum curricula/push.yaml] [--episodes 40]
     [--warmup 1000] [--rounds 2] [--out benchmarks/results/bench_train.json]

Both learners run the same workload on the same env (stage 0 of the curriculum, coher_kit.sim's
StageEnv): `warmup` random-action steps, then `episodes` training episodes of T steps with
`batches` gradient updates after each one (SB3: train_freq=(1, "episode"), gradient_steps=batches),
3 x 256 actor and critic, batch 256, Adam 1e-3, gamma 0.98, tau 0.05, HER future k = 4, Gaussian
noise 0.2, one torch thread per Python thread, on the CPU, one env. "ours" is the setting for
two cores: the gradient batches overlap the episodes (overlap_updates), the episodes are played in
a collector process (collector=process) and the actor's and critic's gradients are computed on two
threads (parallel_grads) once the collector has finished its episode, on one while it plays
(grads_yield); "ours_no_yield" keeps two gradient threads throughout; "ours_thread_collector" plays the episodes on a thread of the learner's
process instead (same numbers, shared interpreter lock); "ours_sequential" is one thread in the
authors' order (batches after each episode, gradients one after the other); "ours_default" is the
runtime a user's `coher-kit train` gets here with no option set (the profile chosen from the cores,
its kernels probed); "ours_onednn" is
"ours" with cpu_linear=onednn (the same fp32 products in oneDNN's kernels instead of the BLAS torch
was built with; other last bits, so not the same numbers); "ours_bf16" is "ours" with
precision=bf16 (in bfloat16 only where the CPU has the instructions: machine.cpu_bf16_matmul_active). SB3 runs with 1 and with 2 torch threads and the
speed-up is taken against the faster of the two. Our one deterministic test round at the end is
included in our time. Rates: env steps/s and gradient updates/s over the whole run.
cpu_s: the CPU time (user + system, every thread, the collector process included) spent inside
the timed run. Our best round's cpu_s divided by the number of cores is the least wall time this
work could take here however well it overlapped; `speedup_ceiling_vs_sb3` is SB3's wall time over
that, the most that more overlap alone could give (only less CPU work per update or per step can
go beyond it). `speedup_floor_vs_sb3` goes one step further down: SB3's wall time over `floor_s`,
the update's matrix products alone (their flops counted from the layer shapes as
bench_update_flops.py does, at this core's rate on a 256 x 256 x 256 product, measured before each
round with torch's default kernel and with oneDNN's, the faster of the two) plus the CPU time our collector process spent on the episodes (physics, acting, the pipe),
spread evenly over the cores: a learner that does these products at this rate and plays its
episodes as cheaply as ours cannot get past it. `ours_wall_over_floor` is how far our best round
is from it.
Each learner's best round is kept (other load on a shared machine only slows rounds down); the
speed-up is also given as the median over rounds of the ratio within each round (SB3's faster
setting of that round over ours), which a changing load mostly cancels.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path

from coher_kit.perf import cpu_meter, products_floor_s, update_flops

REPO = Path(__file__).resolve().parents[1]


def run_ours(curriculum: Path, episodes: int, warmup: int, batches: int, num_envs: int, overlap: bool,
             precision: str = "fp32", parallel_grads: bool = True, collector: str = "thread", **extra) -> dict:
    from coher_kit.train.config import TrainConfig
    from coher_kit.train.envs import curriculum_task

    task = curriculum_task(curriculum)
    cfg = TrainConfig(**_work(task, episodes, warmup, batches), precision=precision, num_envs=num_envs,
                      overlap_updates=overlap, torch_threads=1, parallel_grads=parallel_grads, collector=collector,
                      **extra)
    return _timed(task, cfg)


def _work(task, episodes: int, warmup: int, batches: int) -> dict:
    """The workload's settings (every row the same): warm-up, episodes, batches, no test rounds."""
    warm_eps = -(-warmup // task.episode_steps)
    # SB3 trains once num_timesteps > learning_starts; +1 makes ours start on the same episode
    return dict(max_episodes=warm_eps + episodes, warmup_steps=warm_eps * task.episode_steps + 1,
                batches_per_episode=batches, prioritization="uniform", eval_every_episodes=10**9, test_rollouts=1,
                device="cpu")


def run_default(curriculum: Path, episodes: int, warmup: int, batches: int) -> dict:
    """The same workload with the runtime a user's `coher-kit train` gets here without any option:
    the profile chosen from the cores and its kernel probe (`cpu_linear: auto` resolved as a run's
    start resolves it)."""
    from coher_kit.train.api import _resolve_kernels
    from coher_kit.train.config import TrainConfig
    from coher_kit.train.envs import curriculum_task
    from coher_kit.train.runtime import PROFILES, RUNTIME_FIELDS, resolve_profile

    task = curriculum_task(curriculum)
    profile, chosen = resolve_profile(None)
    cfg, probe = _resolve_kernels(TrainConfig(**_work(task, episodes, warmup, batches), **PROFILES[profile].values))
    out = _timed(task, cfg)
    out["runtime"] = {"profile": profile, "chosen": chosen, "values": {k: getattr(cfg, k) for k in RUNTIME_FIELDS},
                      "kernel_probe_choice": None if probe is None else probe.get("choice")}
    return out


def _timed(task, cfg) -> dict:
    """One timed run of the workload: wall time, env steps, updates, CPU time (collector included)."""
    from coher_kit.train.trainer import Trainer

    tr = Trainer(task, cfg)
    try:
        # the collector process (collector=process) started in Trainer(); its start-up is not counted
        worker = [tr.rollouts._proc.pid] if cfg.collector == "process" else []
        cpu_used, collector_used = cpu_meter([os.getpid()] + worker), cpu_meter(worker)
        t = time.perf_counter()
        res = tr.run()
        wall = time.perf_counter() - t
        cpu_s = cpu_used()
        collector_cpu_s = collector_used() if worker else None
        obs, goal, act = tr._dims()
    finally:
        tr.close()
    out = {"wall_s": wall, "env_steps": res.env_steps, "updates": tr.agent.updates, "cpu_s": cpu_s}
    if worker:
        # the episodes' share of cpu_s (physics, acting, the pipe), and the update's product work
        out["collector_cpu_s"] = collector_cpu_s
        out["flops_per_update"] = update_flops(cfg.batch_size, obs, goal, act, tuple(cfg.hidden_sizes))
    return out


def reference_gflops(products: int = 200, kernel: str = "blas") -> float:
    """This core's fp32 rate on the networks' big layer ([256, 256] @ [256, 256], one thread), as
    bench_update_flops.py measures it (kernel blas) or in oneDNN's inner product (onednn)."""
    import torch

    from bench_update_flops import reference_gflops as measure

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        measure(products // 4, kernel)  # warm-up
        return measure(products, kernel)
    finally:
        torch.set_num_threads(threads)


def floor_s(run: dict, gflops: float, cores: int) -> float:
    """The least wall time of this workload for any learner doing the update's matrix products at
    `gflops` per core while its episodes cost what our collector process spent on them, spread
    evenly over `cores` (coher_kit.perf.products_floor_s). Faster physics would shorten SB3's run
    as well; this bounds only the learner's side."""
    return products_floor_s(run["updates"], run["flops_per_update"], run["collector_cpu_s"], gflops, cores)


def run_sb3(curriculum: Path, episodes: int, warmup: int, batches: int, threads: int = 1) -> dict:
    import numpy as np
    import torch
    from stable_baselines3 import DDPG, HerReplayBuffer
    from stable_baselines3.common.noise import NormalActionNoise

    from coher_kit.sim.env import StageEnv

    torch.set_num_threads(threads)
    env = StageEnv(curriculum)
    T = env.max_episode_steps
    warm_eps = -(-warmup // T)
    total = (warm_eps + episodes) * T

    model = DDPG("MultiInputPolicy", env, replay_buffer_class=HerReplayBuffer,
                 replay_buffer_kwargs=dict(n_sampled_goal=4, goal_selection_strategy="future"),
                 learning_rate=1e-3, buffer_size=total + 1, learning_starts=warm_eps * T, batch_size=256,
                 tau=0.05, gamma=0.98, train_freq=(1, "episode"), gradient_steps=batches,
                 action_noise=NormalActionNoise(np.zeros(4), 0.2 * np.ones(4)),
                 policy_kwargs=dict(net_arch=[256, 256, 256]), device="cpu", seed=0, verbose=0)
    cpu_used = cpu_meter([os.getpid()])
    t = time.perf_counter()
    model.learn(total_timesteps=total)
    wall = time.perf_counter() - t
    return {"wall_s": wall, "env_steps": int(model.num_timesteps), "updates": int(model._n_updates),
            "cpu_s": cpu_used()}


def main() -> None:
    from coher_kit._fs import write_atomic
    from coher_kit.train.runtime.kernels import cpu_bf16_matmul_active
    from coher_kit.train.rundir import library_versions, machine_info

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--curriculum", type=Path, default=REPO / "curricula" / "push.yaml")
    ap.add_argument("--episodes", type=int, default=40)
    ap.add_argument("--warmup", type=int, default=1000)
    ap.add_argument("--batches", type=int, default=20)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--out", type=Path, default=REPO / "benchmarks" / "results" / "bench_train.json")
    args = ap.parse_args()

    rounds: dict[str, list[dict]] = {"ours": [], "ours_default": [], "ours_no_yield": [], "ours_thread_collector": [], "ours_sequential": [],
                                     "ours_onednn": [], "ours_bf16": [], "sb3": [], "sb3_2threads": []}
    work = (args.curriculum, args.episodes, args.warmup, args.batches)
    from coher_kit.train.runtime.kernels import onednn_available

    onednn = onednn_available()  # False: a torch build without oneDNN, no ours_onednn row
    gflops: list[float] = []
    gflops_onednn: list[float] = []
    for _ in range(args.rounds):
        gflops.append(reference_gflops())
        if onednn:
            gflops_onednn.append(reference_gflops(kernel="onednn"))
        rounds["ours"].append(run_ours(*work, 1, True, collector="process"))
        rounds["ours_default"].append(run_default(*work))
        rounds["ours_no_yield"].append(run_ours(*work, 1, True, collector="process", grads_yield=False))
        rounds["ours_thread_collector"].append(run_ours(*work, 1, True))
        rounds["ours_sequential"].append(run_ours(*work, 1, False, parallel_grads=False))
        if onednn:
            rounds["ours_onednn"].append(run_ours(*work, 1, True, collector="process", cpu_linear="onednn"))
        rounds["ours_bf16"].append(run_ours(*work, 1, True, "bf16", collector="process"))
        rounds["sb3"].append(run_sb3(*work))
        rounds["sb3_2threads"].append(run_sb3(*work, threads=2))
    best = {k: min(v, key=lambda r: r["wall_s"]) for k, v in rounds.items() if v}
    for r in best.values():
        r["env_steps_per_s"] = r["env_steps"] / r["wall_s"]
        r["updates_per_s"] = r["updates"] / r["wall_s"]
    sb3_key = min(("sb3", "sb3_2threads"), key=lambda k: best[k]["wall_s"])
    sb3_wall = best[sb3_key]["wall_s"]
    ratio = sb3_wall / best["ours"]["wall_s"]
    per_round = [min(a["wall_s"], b["wall_s"]) / o["wall_s"]
                 for o, a, b in zip(rounds["ours"], rounds["sb3"], rounds["sb3_2threads"])]
    # our CPU work spread perfectly over every core is the least wall time this code could take
    # here; SB3's wall time over it bounds the speed-up that better overlap alone could reach
    ours_cpu, ncpu = best["ours"].get("cpu_s"), os.cpu_count()
    ceiling = sb3_wall / (ours_cpu / ncpu) if ours_cpu else None
    # below that: the products alone at this core's rate (median over the rounds, the faster of
    # the two kernels) plus the episodes
    ref_gflops = max(statistics.median(gflops), statistics.median(gflops_onednn) if gflops_onednn else 0.0)
    floor = floor_s(best["ours"], ref_gflops, ncpu) if best["ours"].get("collector_cpu_s") is not None else None
    result = {
        "benchmark": "bench_train", "curriculum": str(args.curriculum.relative_to(REPO)) if args.curriculum.is_relative_to(REPO) else str(args.curriculum),
        "workload": {"warmup_steps": args.warmup, "episodes": args.episodes, "batches_per_episode": args.batches,
                     "batch_size": 256, "hidden": [256, 256, 256]},
        "best": best, "rounds": rounds, "sb3_reference": sb3_key, "speedup_vs_sb3": ratio,
        "speedup_vs_sb3_per_round": per_round, "speedup_vs_sb3_median_of_rounds": statistics.median(per_round),
        "speedup_ceiling_vs_sb3": ceiling,
        "reference_gflops_per_core": gflops, "reference_gflops_onednn_per_core": gflops_onednn,
        "floor_gflops_per_core": ref_gflops, "floor_s": floor,
        "speedup_floor_vs_sb3": None if floor is None else sb3_wall / floor,
        "ours_wall_over_floor": None if floor is None else best["ours"]["wall_s"] / floor,
        "speedup_default_runtime_vs_sb3": sb3_wall / best["ours_default"]["wall_s"],
        "speedup_default_runtime_vs_sb3_per_round": [min(a["wall_s"], b["wall_s"]) / o["wall_s"] for o, a, b in
                                                     zip(rounds["ours_default"], rounds["sb3"], rounds["sb3_2threads"])],
        "default_runtime": best["ours_default"].get("runtime"),
        "speedup_no_yield_vs_sb3": sb3_wall / best["ours_no_yield"]["wall_s"],
        "speedup_thread_collector_vs_sb3": sb3_wall / best["ours_thread_collector"]["wall_s"],
        "speedup_sequential_vs_sb3": sb3_wall / best["ours_sequential"]["wall_s"],
        "speedup_onednn_vs_sb3": sb3_wall / best["ours_onednn"]["wall_s"] if onednn else None,
        "speedup_onednn_vs_sb3_per_round": [min(a["wall_s"], b["wall_s"]) / o["wall_s"] for o, a, b in
                                            zip(rounds["ours_onednn"], rounds["sb3"], rounds["sb3_2threads"])],
        "speedup_bf16_vs_sb3": sb3_wall / best["ours_bf16"]["wall_s"],
        "target_speedup": 2.0, "machine": {"python": platform.python_version(), **machine_info(),
                                           # False: ours_bf16 ran fp32 products (no bfloat16 instructions)
                                           "cpu_bf16_matmul_active": cpu_bf16_matmul_active()},
        "versions": library_versions(),
    }
    write_atomic(args.out, json.dumps(result, indent=2) + "\n")
    o, s = best["ours"], best[sb3_key]
    print(f"bench_train: ours {o['env_steps_per_s']:.0f} steps/s {o['updates_per_s']:.1f} updates/s | "
          f"{sb3_key} {s['env_steps_per_s']:.0f} steps/s {s['updates_per_s']:.1f} updates/s | speed-up {ratio:.2f}x "
          f"(median of rounds {result['speedup_vs_sb3_median_of_rounds']:.2f}x; ceiling on {ncpu} cores "
          f"{'-' if ceiling is None else format(ceiling, '.2f')}x; "
          f"floor of the products at {ref_gflops:.0f} Gflop/s per core {'-' if floor is None else format(sb3_wall / floor, '.2f')}x) "
          f"(the default runtime, no option set: {result['speedup_default_runtime_vs_sb3']:.2f}x; "
          f"two gradient threads throughout: {result['speedup_no_yield_vs_sb3']:.2f}x; thread collector: {result['speedup_thread_collector_vs_sb3']:.2f}x; sequential: "
          f"{result['speedup_sequential_vs_sb3']:.2f}x; "
          f"fp32 in oneDNN's kernels: {'-' if not onednn else format(result['speedup_onednn_vs_sb3'], '.2f')}x; "
          f"bf16: {result['speedup_bf16_vs_sb3']:.2f}x; "
          f"target 2x) -> {args.out}")


if __name__ == "__main__":
    main()
