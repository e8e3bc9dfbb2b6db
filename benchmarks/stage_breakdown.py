"""Where the episodes go: episodes per stage of the runs through the stages, per arm of bench_sample_efficiency.py.

Run: python benchmarks/stage_breakdown.py [RESULTS.json ...]
     [--out benchmarks/results/stage_breakdown.json]

Reads results files of benchmarks/bench_sample_efficiency.py (default: every
benchmarks/results/bench_sample_efficiency*.json with runs through the stages: COHER's, and HGG's
or CHER's where the file's --config sets `stage_shifts: true`; an arm is a file and one such
method, named after the file, with " hgg" / " cher" added where the file also has COHER runs) and gives, per arm and stage, the
episodes spent on that stage by the runs that passed it (count, median, mean, sd, min, max), the
runs still on it (their episodes so far there are a lower bound, so they are listed apart and not
averaged in), each stage's share of the sum of the stage means, and the same statistics of the
whole count over the runs that passed every stage. The paper's mean episodes per
stage (FetchPush, section V) stand beside. Nothing is trained: this reads what the sweeps recorded.
Stages are numbered from 1 in the printed lines, as in the paper; the JSON's `stage_index` counts
from 0, as the trainer's metrics do. Writes a JSON file and prints one line per arm, then a
one-line summary.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
PREFIX = "bench_sample_efficiency"


def arm_name(path: Path) -> str:
    stem = path.stem
    return stem[len(PREFIX) + 1:] if stem.startswith(PREFIX + "_") else ("base" if stem == PREFIX else stem)


def stage_stats(values: list[int]) -> dict:
    if not values:
        return {"passed": 0}
    return {"passed": len(values), "median": float(statistics.median(values)),
            "mean": round(statistics.fmean(values), 1),
            "sd": round(statistics.stdev(values), 1) if len(values) > 1 else None,
            "min": min(values), "max": max(values)}


def staged_methods(results: dict) -> list[str]:
    """The methods of a results file whose runs move through the stages (the trainer's own rule,
    `shifts_stages`, on the file's --config overrides), in the file's order. Raises ConfigError."""
    from coher_kit.train.config import build_config, shifts_stages

    overrides = results.get("config_overrides") or {}
    methods = list(dict.fromkeys(r["method"] for r in results["runs"]))
    return [m for m in methods if shifts_stages(build_config(overrides, method=m))]


def breakdown(results: dict, n_stages: int, method: str = "coher") -> dict:
    """Per-stage statistics of one method's runs in one results file of bench_sample_efficiency.py."""
    runs = [r for r in results["runs"] if r["method"] == method]
    stages = []
    for i in range(n_stages):
        done = [int(r["episodes_per_stage"][i]) for r in runs if len(r["episodes_per_stage"]) > i]
        # a run that has not passed stage i but is on it: episodes so far on it (a lower bound)
        on_it = [{"seed": r["seed"], "episodes_so_far": int(r["episodes"]) - sum(r["episodes_per_stage"])}
                 for r in runs if r["status"] != "passed" and len(r["episodes_per_stage"]) == i]
        stages.append({"stage_index": i, **stage_stats(done), "unfinished": on_it})  # 0 = stage 1
    means = [s.get("mean") for s in stages]
    if all(m is not None for m in means):
        total = sum(means)
        for s in stages:
            s["share_of_mean_total"] = round(s["mean"] / total, 3)
    passed = [int(r["episodes"]) for r in runs if r["status"] == "passed"]
    return {"method": method, "runs": len(runs), "passed": len(passed), "seeds": [r["seed"] for r in runs],
            "config_overrides": results.get("config_overrides", {}), "stages": stages,
            "total_of_passed_runs": stage_stats(passed)}


def main() -> None:
    from coher_kit._fs import write_atomic
    from coher_kit.sweep.stats import PAPER_TABLE1
    from coher_kit.train.config import ConfigError

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", type=Path, nargs="*")
    ap.add_argument("--out", type=Path, default=REPO / "benchmarks" / "results" / "stage_breakdown.json")
    args = ap.parse_args()
    paths = args.results or sorted((REPO / "benchmarks" / "results").glob(PREFIX + "*.json"))
    paper = PAPER_TABLE1["push"]["episodes_per_stage_coher"]
    arms = {}
    for path in paths:
        try:
            results = json.loads(path.read_text())
            curriculum = results["curriculum"]
            results["runs"]
        except (OSError, ValueError, KeyError, TypeError) as e:
            raise SystemExit(f"{path}: not a results file of bench_sample_efficiency.py ({e})") from None
        if curriculum != "push.yaml":
            raise SystemExit(f"{path}: curriculum {curriculum!r}; the paper's per-stage means are for push.yaml")
        try:
            methods = staged_methods(results)
        except ConfigError as e:
            raise SystemExit(f"{path}: config_overrides: {e}") from None
        for method in methods:
            arm = breakdown(results, len(paper), method)
            arm["file"] = path.name
            arms[arm_name(path) + ("" if method == "coher" or "coher" not in methods else f" {method}")] = arm
    if not arms:
        raise SystemExit("no runs through the stages (COHER, or HGG / CHER with stage_shifts) in "
                         + ", ".join(str(p) for p in paths))
    doc = {"benchmark": "stage_breakdown", "episode_counting": "training episodes of 100 steps; "
           "test rollouts not counted", "paper_mean_episodes_per_stage": paper, "arms": arms}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(args.out, json.dumps(doc, indent=2) + "\n")

    def cell(s: dict) -> str:
        text = f"{s['median']:,.0f} ({s['passed']})" if s["passed"] else "-"
        return text + (f" +{len(s['unfinished'])} on it" if s["unfinished"] else "")

    print(f"{'paper (mean, 40)':>18}: " + " / ".join(f"{m:,.0f}" for m in paper))
    for name, arm in arms.items():
        print(f"{name:>18}: median per stage (runs that passed it) " + " / ".join(cell(s) for s in arm["stages"]))
    largest = {name: max(arm["stages"], key=lambda s: s.get("share_of_mean_total", -1)) for name, arm in arms.items()}
    parts = [f"{n} stage {s['stage_index'] + 1} {s['share_of_mean_total']:.0%}" for n, s in largest.items() if "share_of_mean_total" in s]
    print(f"stage_breakdown: {len(arms)} arms; largest share of the mean total: {', '.join(parts)} -> {args.out}")


if __name__ == "__main__":
    main()
