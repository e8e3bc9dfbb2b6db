"""Env speed: our StageEnv vs raw MuJoCo physics vs gymnasium-robotics FetchPush-v4; vector env; stage switch.

Run: python benchmarks/bench_env.py [--steps 2000] [--rounds 5] [--out benchmarks/results/bench_env.json]
Every rate is env steps per second (one step = 20 x 0.002 s of physics), measured in this one
process on this machine, with random actions in [-1, 1]. The methods are measured in interleaved
rounds and each keeps its best round: other load only ever slows a round down, so the best round
is the closest to the unloaded rate and the ratios compare like with like.

* raw: `mujoco.mj_step(m, d, nstep=20)` on the same compiled model (push curriculum, stage 0),
  replaying the mocap targets our env produced and holding the fingers closed as push does, so
  the physics sees the same motions and contacts.
* ours: StageEnv.step (action scaling, mocap, finger blocking, 25-value observation, reward).
* stock: gymnasium-robotics FetchPush-v4 (joint-type patch applied, see tests/sim/reference.py).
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
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import mujoco  # noqa: E402

from coher_kit.curriculum.loader import load_curriculum  # noqa: E402
from coher_kit.sim.env import StageEnv  # noqa: E402
from coher_kit.sim.vector import StageVecEnv  # noqa: E402
from tests.sim.reference import make_reference  # noqa: E402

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


def rate_async(n: int, steps: int) -> float:
    import gymnasium

    fns = [lambda: StageEnv(CURRICULUM) for _ in range(n)]
    vec = gymnasium.vector.AsyncVectorEnv(fns, shared_memory=True, context="fork")
    vec.reset(seed=0)
    acts = _actions(steps, n)
    t = time.perf_counter()
    for i in range(steps):
        vec.step(acts[i])  # StageEnv truncates itself; gymnasium auto-resets
    r = steps * n / (time.perf_counter() - t)
    vec.close()
    return r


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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000, help="env steps per round and method")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--vec-envs", type=int, default=2, help="N for the vector env")
    ap.add_argument("--out", type=Path, default=REPO / "benchmarks" / "results" / "bench_env.json")
    args = ap.parse_args()

    cur = load_curriculum(CURRICULUM)
    horizon = cur.episode_steps
    ours_env = StageEnv(cur)
    stock = make_reference("FetchPush-v4")
    vec_threads = StageVecEnv(cur, args.vec_envs)
    vec_serial = StageVecEnv(cur, args.vec_envs, workers=0)
    pos, quat = record_mocap(ours_env, args.steps)

    raw_envs = [StageEnv(cur) for _ in range(args.vec_envs)]
    keys = ("raw", "ours", "stock", "raw_threads", "vec_threads", "vec_serial", "vec_processes")
    rounds: dict[str, list[float]] = {k: [] for k in keys}
    for _ in range(args.rounds):
        rounds["raw"].append(rate_raw(ours_env, pos, quat))
        rounds["raw_threads"].append(rate_raw_parallel(raw_envs, pos[: args.steps // args.vec_envs], quat))
        rounds["ours"].append(rate_env(ours_env, args.steps, horizon))
        rounds["stock"].append(rate_env(stock, args.steps, 50))
        rounds["vec_threads"].append(rate_vec(vec_threads, args.steps // args.vec_envs, horizon))
        rounds["vec_serial"].append(rate_vec(vec_serial, args.steps // args.vec_envs, horizon))
        rounds["vec_processes"].append(rate_async(args.vec_envs, args.steps // args.vec_envs))
    best = {k: max(v) for k, v in rounds.items()}
    sw_only, sw_reset = switch_ms(StageEnv(cur))
    vec_threads.close()
    vec_serial.close()

    result = {
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "mujoco": mujoco.__version__,
                    "platform": platform.platform()},
        "steps_per_round": args.steps,
        "rounds": args.rounds,
        "vec_envs": args.vec_envs,
        "steps_per_s_best": {k: round(v, 1) for k, v in best.items()},
        "steps_per_s_all_rounds": {k: [round(x, 1) for x in v] for k, v in rounds.items()},
        "ratios": {
            "ours_vs_raw": round(best["ours"] / best["raw"], 3),
            "ours_vs_stock": round(best["ours"] / best["stock"], 3),
            "vec_threads_vs_one_env": round(best["vec_threads"] / best["ours"], 3),
            "vec_processes_vs_one_env": round(best["vec_processes"] / best["ours"], 3),
            "vec_threads_vs_serial": round(best["vec_threads"] / best["vec_serial"], 3),
            # what the machine gave two threads of bare physics: the ceiling for any vector env
            "raw_threads_vs_raw": round(best["raw_threads"] / best["raw"], 3),
        },
        "stage_switch_ms": {"set_stage": round(sw_only, 4), "set_stage_and_reset": round(sw_reset, 4)},
        "targets": {"ours_vs_raw": 0.95, "ours_vs_stock": 1.0, "vec_threads_vs_one_env": 1.7, "stage_switch_ms": 5.0},
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_suffix(".tmp")
    tmp.write_text(json.dumps(result, indent=2) + "\n")
    os.replace(tmp, args.out)
    r = result["ratios"]
    print(
        f"bench_env: ours {best['ours']:.0f}/s = {r['ours_vs_raw']:.2f}x raw physics ({best['raw']:.0f}/s), "
        f"{r['ours_vs_stock']:.2f}x FetchPush-v4 ({best['stock']:.0f}/s); {args.vec_envs} envs on threads "
        f"{r['vec_threads_vs_one_env']:.2f}x one env (processes {r['vec_processes_vs_one_env']:.2f}x, "
        f"bare physics on {args.vec_envs} threads {r['raw_threads_vs_raw']:.2f}x); "
        f"stage switch {sw_only:.3f} ms ({sw_reset:.3f} ms with reset) -> {args.out.relative_to(REPO) if args.out.is_relative_to(REPO) else args.out}"
    )


if __name__ == "__main__":
    main()
