"""Wall-clock to pass every stage: `coher-kit train` as a user runs it, one run at a time on the whole
machine, with early-stopped evaluation (the default) and with every test rollout played.

Run: python benchmarks/bench_wallclock.py [--curriculum curricula/push.yaml] [--recipe fast]
     [--seeds 10,11,12] [--max-episodes 30000] [--runs-root runs/bench_wallclock]
     [--out benchmarks/results/bench_wallclock.json]

For each seed: `coher-kit train CURRICULUM --recipe R --seed S` with the default runtime (no
hand-set option: the runtime profile and its kernel probe choose), then the same with
`--set eval_early_stop=false`. Both must shift at the same episodes (the early stop decides as the
full evaluation would); the result gives per seed the minutes to pass all stages in each mode,
their medians, the ratio of the evaluation time (timing.json: `evaluation`) and of the wall time,
and where the time went per stage and part (acting, updates, normaliser, replay, HGG,
evaluation, checkpoints, other). A run that stops at --max-episodes unsolved is reported as such
and left out of the medians. Runs are resumed where they stopped when the script is started
again (each run directory is kept under --runs-root). Targets (issue: push with the fast recipe):
median at most 15 minutes with early stop; evaluation at least 2x shorter than full evaluation.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
MODES = {"early_stop": [], "full_eval": ["--set", "eval_early_stop=false"]}


def train(curriculum: Path, recipe: str, seed: int, run_dir: Path, extra: list[str], max_episodes: int) -> dict:
    """Run (or continue) one training run to its end; its summary, timing and shifts."""
    cmd = [sys.executable, "-m", "coher_kit", "train", str(curriculum), "--recipe", recipe, "--seed", str(seed),
           "--max-episodes", str(max_episodes), "--run-dir", str(run_dir), "--no-progress", *extra]
    if (run_dir / "summary.json").exists():
        pass  # finished earlier
    else:
        if (run_dir / "config.yaml").exists():
            cmd.append("--resume")
        subprocess.run(cmd, check=True, cwd=REPO)
    summary = json.loads((run_dir / "summary.json").read_text())
    timing = json.loads((run_dir / "timing.json").read_text())
    runtime = json.loads((run_dir / "runtime.json").read_text())
    shifts = [json.loads(line)["episodes"] for line in (run_dir / "events.jsonl").read_text().splitlines()
              if json.loads(line).get("event") in ("shift", "passed")]
    return {"result": summary["result"], "episodes": summary["episodes"], "shift_episodes": shifts,
            "wall_min": round(timing["total"]["seconds"] / 60.0, 2),
            "evaluation_min": round(timing["total"]["parts"]["evaluation"] / 60.0, 2),
            "timing": timing, "runtime": {k: runtime[k] for k in ("profile", "chosen", "values") if k in runtime}
            | ({"kernel_probe": runtime["kernel_probe"]} if "kernel_probe" in runtime else {})}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--curriculum", type=Path, default=REPO / "curricula" / "push.yaml")
    ap.add_argument("--recipe", default="fast")
    ap.add_argument("--seeds", default="10,11,12")
    ap.add_argument("--max-episodes", type=int, default=30000)
    ap.add_argument("--runs-root", type=Path, default=REPO / "runs" / "bench_wallclock")
    ap.add_argument("--out", type=Path, default=REPO / "benchmarks" / "results" / "bench_wallclock.json")
    args = ap.parse_args()
    from coher_kit._fs import write_atomic
    from coher_kit.train.rundir import library_versions, machine_info

    args.curriculum = args.curriculum.resolve()
    seeds = [int(s) for s in args.seeds.split(",")]
    runs: dict[str, dict[int, dict]] = {m: {} for m in MODES}
    for seed in seeds:  # one run at a time: each has the whole machine
        for mode, extra in MODES.items():
            runs[mode][seed] = train(args.curriculum, args.recipe, seed, args.runs_root / mode / f"seed_{seed}",
                                     extra, args.max_episodes)
    passed = [s for s in seeds if all(runs[m][s]["result"] == "passed" for m in MODES)]
    same_shifts = all(runs["early_stop"][s]["shift_episodes"] == runs["full_eval"][s]["shift_episodes"] for s in seeds)

    def med(mode: str, key: str) -> float | None:
        vals = [runs[mode][s][key] for s in passed]
        return round(statistics.median(vals), 2) if vals else None

    eval_ratio = [runs["full_eval"][s]["evaluation_min"] / runs["early_stop"][s]["evaluation_min"] for s in passed
                  if runs["early_stop"][s]["evaluation_min"] > 0]
    wall_ratio = [runs["full_eval"][s]["wall_min"] / runs["early_stop"][s]["wall_min"] for s in passed]
    doc = {"benchmark": "bench_wallclock", "curriculum": str(args.curriculum.relative_to(REPO)), "recipe": args.recipe,
           "seeds": seeds, "max_episodes": args.max_episodes, "passed_seeds": passed,
           "identical_shifts": same_shifts,
           "median_minutes": {m: med(m, "wall_min") for m in MODES},
           "median_evaluation_minutes": {m: med(m, "evaluation_min") for m in MODES},
           "evaluation_time_ratio_full_over_early": round(statistics.median(eval_ratio), 2) if eval_ratio else None,
           "wall_ratio_full_over_early": round(statistics.median(wall_ratio), 2) if wall_ratio else None,
           "targets": {"median_minutes_early_stop_at_most": 15.0, "evaluation_time_ratio_at_least": 2.0},
           "runs": {m: {str(s): r for s, r in per.items()} for m, per in runs.items()},
           "versions": library_versions(), "machine": machine_info(None) | {"cpus": os.cpu_count(),
                                                                            "platform": platform.platform()}}
    write_atomic(args.out, json.dumps(doc, indent=2) + "\n")
    print(f"bench_wallclock: {args.recipe} on {doc['curriculum']}, seeds {args.seeds}: median "
          f"{doc['median_minutes']['early_stop']} min with early stop, {doc['median_minutes']['full_eval']} min "
          f"with full evaluation ({len(passed)}/{len(seeds)} passed); evaluation {doc['evaluation_time_ratio_full_over_early']}x "
          f"shorter; identical shifts: {same_shifts}; wrote {args.out}")


if __name__ == "__main__":
    main()
