"""Sample efficiency: training episodes until every stage is passed, per seed, COHER vs HER.

Run: python benchmarks/bench_sample_efficiency.py [--curriculum curricula/push.yaml]
     [--methods coher her] [--seeds 0 1 2] [--max-episodes 60000] [--jobs 1] [--config FILE]
     [--runs-root runs/bench_sample_efficiency] [--out benchmarks/results/bench_sample_efficiency.json]

A long benchmark (hours per seed on a laptop CPU for push.yaml): run it in the background. Each
(method, seed) is an ordinary `coher-kit train` run in <runs-root>/<method>-s<seed>, so a killed
benchmark continues with the same command (runs resume from their checkpoints; finished runs
are read from their summary.json). An "episode" is one training episode of T steps on any stage
(test rollouts are not counted); the paper counts the same way (Table 1, Fig. 3/4).
The paper's FetchPush numbers (Table 1): COHER median 20,450 episodes (mean 21,287), HER median
27,050 (mean 28,594).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

PAPER = {"push": {"coher": {"median": 20450, "mean": 21287}, "her": {"median": 27050, "mean": 28594}},
         "pick_and_place": {"coher": {"median": 18800, "mean": 22101}, "her": {"median": 31850, "mean": 50502}}}


def one_run(curriculum: str, method: str, seed: int, max_episodes: int, root: str, config: str | None) -> dict:
    from coher_kit.train.api import prepare_training

    run_dir = Path(root) / f"{method}-s{seed}"
    summary = run_dir / "summary.json"
    if summary.exists():
        return json.loads(summary.read_text())
    resume = (run_dir / "run.json").exists()
    trainer = prepare_training(Path(curriculum), method=method, seed=seed, run_dir=run_dir, resume=resume,
                               max_episodes=max_episodes, config=Path(config) if config else None)
    try:
        trainer.run()
        return trainer.summary()
    finally:
        trainer.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--curriculum", type=Path, default=REPO / "curricula" / "push.yaml")
    ap.add_argument("--methods", nargs="+", default=["coher", "her"])
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--max-episodes", type=int, default=60000)
    ap.add_argument("--jobs", type=int, default=1, help="runs in parallel (each uses num_envs worker processes)")
    ap.add_argument("--config", type=Path, default=None, help="config overrides for every run")
    ap.add_argument("--runs-root", type=Path, default=REPO / "runs" / "bench_sample_efficiency")
    ap.add_argument("--out", type=Path, default=REPO / "benchmarks" / "results" / "bench_sample_efficiency.json")
    args = ap.parse_args()

    jobs = [(str(args.curriculum), m, s, args.max_episodes, str(args.runs_root / args.curriculum.stem),
             str(args.config) if args.config else None) for m in args.methods for s in args.seeds]
    if args.jobs > 1:
        with ProcessPoolExecutor(args.jobs) as pool:
            summaries = list(pool.map(one_run, *zip(*jobs)))
    else:
        summaries = [one_run(*j) for j in jobs]
    per_method: dict[str, dict] = {}
    for m in args.methods:
        runs = [s for s in summaries if s["method"] == m]
        solved = [s["episodes"] for s in runs if s["result"] == "passed"]
        per_method[m] = {
            "episodes_per_seed": {str(s["seed"]): s["episodes"] for s in runs},
            "solved_per_seed": {str(s["seed"]): s["result"] == "passed" for s in runs},
            "shifts_per_seed": {str(s["seed"]): [x["episodes"] for x in s["shifts"]] for s in runs},
            "median_solved": statistics.median(solved) if solved else None,
            "mean_solved": statistics.fmean(solved) if solved else None,
            "solved": f"{len(solved)}/{len(runs)}",
        }
    result = {"benchmark": "bench_sample_efficiency", "curriculum": args.curriculum.name,
              "max_episodes": args.max_episodes, "methods": per_method,
              "paper": PAPER.get(args.curriculum.stem),
              "episode_counting": "training episodes of T steps, all stages; test rollouts not counted"}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    line = "; ".join(f"{m} median {v['median_solved']} episodes (solved {v['solved']})" for m, v in per_method.items())
    print(f"bench_sample_efficiency {args.curriculum.name}: {line} -> {args.out}")


if __name__ == "__main__":
    main()
