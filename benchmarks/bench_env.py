"""Env speed: our StageEnv vs raw MuJoCo physics vs gymnasium-robotics FetchPush-v4; vector env; stage switch.

Run: python benchmarks/bench_env.py [--steps 400] [--rounds 20] [--out benchmarks/results/bench_env.json]
Every rate is env steps per second (one step = 20 x 0.002 s of physics), measured in this one
process on this machine, with random actions in [-1, 1]. Every round measures every method, a
few seconds in all; a ratio is taken within each round and the median over rounds is reported
(with the best round of each method, too), so a shared machine's changing load mostly cancels.

* raw: `mujoco.mj_step(m, d, nstep=20)` on the same compiled model (push curriculum, stage 0),
  replaying the mocap targets our env produced and holding the fingers closed as push does, so
  the physics sees the same motions and contacts.
* ours: StageEnv.step (action scaling, mocap, finger blocking, 25-value observation, reward).
* stock: gymnasium-robotics FetchPush-v4 (joint-type patch applied, see coher_kit/sim/reference.py).
* vector: StageVecEnv with N envs on threads vs the same N envs stepped in one thread, and
  gymnasium's AsyncVectorEnv (worker processes) on the same N envs; raw_threads (bare physics on
  N threads) is the machine's ceiling: on a shared machine it shows how much of the second core
  was really free.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]

import mujoco

from coher_kit.curriculum.loader import load_curriculum
from coher_kit.sim.env import StageEnv
from coher_kit.sim.vector import StageVecEnv
from coher_kit.train.rundir import library_versions, machine_info
from coher_kit.sim.reference import make_reference

CURRICULUM = REPO / "curricula" / "push.yaml"


def _actions(n, k=None, seed=0):
    shape = (n, 4) if k is None else (n, k, 4)
    return np.random.default_rng(seed).uniform(-1, 1, shape).astype(np.float32)


def rate_env(env, steps: int, horizon: int) -> float:
    env.reset(seed=0)
    acts = _actions(steps)
    t = time.perf_counter()
    for i in range(steps):
        env.step(acts[i])
        if (i + 1) % horizon == 0:
            env.reset()
    return steps / (time.perf_counter() - t)


def record_mocap(env: StageEnv, steps: int) -> tuple[np.ndarray, np.ndarray]:
    env.reset(seed=0)
    acts = _actions(steps)
    pos, quat = np.zeros((steps, 3)), np.zeros((steps, 4))
    for i in range(steps):
        env.step(acts[i])
        pos[i], quat[i] = env.data.mocap_pos[0], env.data.mocap_quat[0]
    return pos, quat


def rate_raw(env: StageEnv, pos: np.ndarray, quat: np.ndarray) -> float:
    env.reset(seed=0)
    m, d = env.model, env.data
    fingers = env._sim.finger_qadr
    t = time.perf_counter()
    for i in range(len(pos)):
        d.mocap_pos[0] = pos[i]
        d.mocap_quat[0] = quat[i]
        mujoco.mj_step(m, d, nstep=20)
        d.qpos[fingers] = 0.0  # push keeps the fingers closed; free fingers would be other physics
    return len(pos) / (time.perf_counter() - t)


def rate_raw_parallel(envs: list[StageEnv], pos, quat) -> float:
    """Machine ceiling: each thread replays raw physics on its own env, no Python env code."""
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(len(envs)) as pool:
        t = time.perf_counter()
        list(pool.map(lambda e: rate_raw(e, pos, quat), envs))
        return len(envs) * len(pos) / (time.perf_counter() - t)


def rate_vec(vec, steps: int, horizon: int) -> float:
    vec.reset(seed=0)
    acts = _actions(steps, vec.num_envs)
    t = time.perf_counter()
    for i in range(steps):
        vec.step(acts[i])
        if (i + 1) % horizon == 0:
            vec.reset()
    return steps * vec.num_envs / (time.perf_counter() - t)


def make_async(n: int):
    import gymnasium

    vec = gymnasium.vector.AsyncVectorEnv([lambda: StageEnv(CURRICULUM) for _ in range(n)], shared_memory=True)
    vec.reset(seed=0)
    return vec


def rate_async(vec, steps: int) -> float:
    acts = _actions(steps, vec.num_envs)
    t = time.perf_counter()
    for i in range(steps):
        vec.step(acts[i])  # StageEnv truncates itself; gymnasium auto-resets
    return steps * vec.num_envs / (time.perf_counter() - t)


def switch_ms(env: StageEnv, repeats: int = 200) -> tuple[float, float]:
    t = time.perf_counter()
    for i in range(repeats):
        env.set_stage(i % env.num_stages)
    only = (time.perf_counter() - t) / repeats * 1e3
    t = time.perf_counter()
    for i in range(repeats):
        env.set_stage(i % env.num_stages)
        env.reset()
    return only, (time.perf_counter() - t) / repeats * 1e3


RATIOS = {  # name: (numerator, denominator), each measured within the same round
    "ours_vs_raw": ("ours", "raw"),
    "ours_vs_stock": ("ours", "stock"),
    "vec_threads_vs_one_env": ("vec_threads", "ours"),
    "vec_processes_vs_one_env": ("vec_processes", "ours"),
    "vec_threads_vs_serial": ("vec_threads", "vec_serial"),
    # what the machine gave N threads of bare physics: the ceiling for any vector env
    "raw_threads_vs_raw": ("raw_threads", "raw"),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=400, help="env steps per round and method")
    ap.add_argument("--rounds", type=int, default=20)
    ap.add_argument("--vec-envs", type=int, default=2, help="N for the vector env")
    ap.add_argument("--out", type=Path, default=REPO / "benchmarks" / "results" / "bench_env.json")
    args = ap.parse_args()

    cur = load_curriculum(CURRICULUM)
    horizon = cur.episode_steps
    n = args.vec_envs
    ours_env = StageEnv(cur)
    stock = make_reference("FetchPush-v4")
    raw_envs = [StageEnv(cur) for _ in range(n)]
    vec_threads = StageVecEnv(cur, n)
    vec_serial = StageVecEnv(cur, n, workers=0)
    vec_procs = make_async(n)
    pos, quat = record_mocap(ours_env, args.steps)
    per_env = args.steps // n

    methods = {
        "raw": lambda: rate_raw(ours_env, pos, quat),
        "ours": lambda: rate_env(ours_env, args.steps, horizon),
        "stock": lambda: rate_env(stock, args.steps, 50),
        "raw_threads": lambda: rate_raw_parallel(raw_envs, pos[:per_env], quat),
        "vec_threads": lambda: rate_vec(vec_threads, per_env, horizon),
        "vec_serial": lambda: rate_vec(vec_serial, per_env, horizon),
        "vec_processes": lambda: rate_async(vec_procs, per_env),
    }
    rounds: dict[str, list[float]] = {k: [] for k in methods}
    for _ in range(args.rounds):
        for name, fn in methods.items():
            rounds[name].append(fn())
    best = {k: max(v) for k, v in rounds.items()}
    # Paired ratios: both rates of a ratio come from the same round (seconds apart), so slow
    # changes in the load of a shared machine cancel; the median over rounds is reported.
    paired = {
        k: float(np.median(np.array(rounds[a]) / np.array(rounds[b]))) for k, (a, b) in RATIOS.items()
    }
    sw_only, sw_reset = switch_ms(StageEnv(cur))
    vec_threads.close()
    vec_serial.close()
    vec_procs.close()

    result = {
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "mujoco": mujoco.__version__,
                    "platform": platform.platform(), "load_average_1min_at_end": os.getloadavg()[0], **machine_info()},
        "versions": library_versions(),
        "steps_per_round": args.steps,
        "rounds": args.rounds,
        "vec_envs": n,
        "steps_per_s_best": {k: round(v, 1) for k, v in best.items()},
        "steps_per_s_all_rounds": {k: [round(x, 1) for x in v] for k, v in rounds.items()},
        "ratios_median_of_rounds": {k: round(v, 3) for k, v in paired.items()},
        "ratios_of_best": {k: round(best[a] / best[b], 3) for k, (a, b) in RATIOS.items()},
        "stage_switch_ms": {"set_stage": round(sw_only, 4), "set_stage_and_reset": round(sw_reset, 4)},
        "targets": {"ours_vs_raw": 0.95, "ours_vs_stock": 1.0, "vec_threads_vs_one_env": 1.7, "stage_switch_ms": 5.0},
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_suffix(".tmp")
    tmp.write_text(json.dumps(result, indent=2) + "\n")
    os.replace(tmp, args.out)
    r = paired
    shown = args.out.relative_to(REPO) if args.out.is_relative_to(REPO) else args.out
    print(
        f"bench_env (median of {args.rounds} paired rounds): ours {r['ours_vs_raw']:.2f}x raw physics, "
        f"{r['ours_vs_stock']:.2f}x FetchPush-v4 (best {best['ours']:.0f} / {best['raw']:.0f} / {best['stock']:.0f} "
        f"steps/s); {n} envs on threads {r['vec_threads_vs_one_env']:.2f}x one env (processes "
        f"{r['vec_processes_vs_one_env']:.2f}x; bare physics on {n} threads {r['raw_threads_vs_raw']:.2f}x); "
        f"stage switch {sw_only:.3f} ms ({sw_reset:.3f} ms with reset) -> {shown}"
    )


if __name__ == "__main__":
    main()
