"""Where the episodes go: training episodes per stage, per arm, beside the paper's per-stage means.

An arm is one method's runs through the stages (COHER, and HGG or CHER with `stage_shifts`) in one
input: a results file of `benchmarks/bench_sample_efficiency.py`, or a run or sweep directory.
Per stage it gives the episodes spent there by the runs that passed it (count, median, mean, sd,
min, max), the runs still on it apart (their episodes so far are a lower bound, not averaged in),
each stage's share of the sum of the stage means, and the same statistics of the whole count over
the runs that passed every stage. Episodes are training episodes; test rollouts are not counted.
Stages are numbered from 1 in the printed lines, as in the paper; `stage_index` counts from 0.
"""

from __future__ import annotations

import json
import statistics
from pathlib import Path

from coher_kit.analysis import AnalysisError

RESULTS_PREFIX = "bench_sample_efficiency"


def arm_name(path: Path) -> str:
    """A results file's arm: its name after the benchmark's prefix (`..._n3s50.json` -> `n3s50`)."""
    stem = path.stem
    if path.suffix != ".json":
        return path.name or str(path)
    return stem[len(RESULTS_PREFIX) + 1:] if stem.startswith(RESULTS_PREFIX + "_") else ("base" if stem == RESULTS_PREFIX else stem)


def stage_stats(values: list[int]) -> dict:
    """Count, median, mean, sd, min and max of episode counts ({"passed": 0} for none)."""
    if not values:
        return {"passed": 0}
    return {"passed": len(values), "median": float(statistics.median(values)),
            "mean": round(statistics.fmean(values), 1),
            "sd": round(statistics.stdev(values), 1) if len(values) > 1 else None,
            "min": min(values), "max": max(values)}


def staged_methods(runs: list[dict], overrides_of) -> list[str]:
    """The methods whose runs move through the stages (the trainer's own rule, `shifts_stages`, on
    each run's settings from `overrides_of(run)`), in the runs' order. Raises ConfigError."""
    from coher_kit.train.config import build_config, shifts_stages

    staged = {}
    for r in runs:
        if r["method"] not in staged:
            staged[r["method"]] = shifts_stages(build_config(overrides_of(r), method=r["method"]))
    return [m for m, yes in staged.items() if yes]


def breakdown(runs: list[dict], n_stages: int, method: str = "coher") -> dict:
    """Per-stage statistics of one method's runs (dicts with method, seed, status, episodes and
    episodes_per_stage, as the benchmark's results files hold them)."""
    mine = [r for r in runs if r["method"] == method]
    stages = []
    for i in range(n_stages):
        done = [int(r["episodes_per_stage"][i]) for r in mine if len(r["episodes_per_stage"]) > i]
        # a run that has not passed stage i but is on it: episodes so far on it (a lower bound)
        on_it = [{"seed": r["seed"], "episodes_so_far": int(r["episodes"]) - sum(r["episodes_per_stage"])}
                 for r in mine if r["status"] != "passed" and len(r["episodes_per_stage"]) == i]
        stages.append({"stage_index": i, **stage_stats(done), "unfinished": on_it})
    means = [s.get("mean") for s in stages]
    if all(m is not None for m in means):
        total = sum(means)
        for s in stages:
            s["share_of_mean_total"] = round(s["mean"] / total, 3)
    passed = [int(r["episodes"]) for r in mine if r["status"] == "passed"]
    return {"method": method, "runs": len(mine), "passed": len(passed), "seeds": [r["seed"] for r in mine],
            "stages": stages, "total_of_passed_runs": stage_stats(passed)}


def _paper_means(task: str) -> list[float] | None:
    from coher_kit.sweep.stats import PAPER_TABLE1

    return PAPER_TABLE1.get(task, {}).get("episodes_per_stage_coher")


def _from_results_file(path: Path) -> tuple[str, list[dict], dict]:
    """(task, runs, the file's --config overrides) of a results file of bench_sample_efficiency."""
    try:
        results = json.loads(path.read_text())
        task, runs = Path(results["curriculum"]).stem, list(results["runs"])
        overrides = results.get("config_overrides") or {}
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise AnalysisError(f"{path}: not a results file of bench_sample_efficiency.py ({e})") from None
    return task, runs, overrides


def _from_run_dirs(path: Path) -> tuple[str, list[dict], dict]:
    """(task, runs, no overrides) of the runs in a run or sweep directory (one task only)."""
    from coher_kit.sweep.runs import RunReadError, find_runs

    try:
        records = find_runs([path])
    except RunReadError as e:
        raise AnalysisError(str(e)) from None
    tasks = sorted({r.task for r in records})
    if len(tasks) > 1:
        raise AnalysisError(f"{path}: holds runs of several tasks ({', '.join(tasks)}); give one directory per task")
    runs = [{"method": r.method, "seed": r.seed, "status": r.status, "episodes": r.episodes,
             "episodes_per_stage": r.episodes_per_stage(), "config": r.config or {}} for r in records]
    return tasks[0], runs, {}


def _n_stages(runs: list[dict], paper: list[float] | None) -> int:
    if paper is not None:
        return len(paper)
    return max((len(r["episodes_per_stage"]) + (r["status"] != "passed") for r in runs), default=0)


def arms_of(path: Path) -> dict[str, dict]:
    """The arms of one input (a results file or a run / sweep directory), by name."""
    from coher_kit.train.config import ConfigError

    task, runs, overrides = _from_results_file(path) if path.is_file() else _from_run_dirs(path)
    try:
        methods = staged_methods(runs, lambda r: r.get("config", overrides))
    except ConfigError as e:
        raise AnalysisError(f"{path}: settings: {' '.join(str(e).split())}") from None
    paper = _paper_means(task)
    arms = {}
    for method in methods:
        arm = breakdown(runs, _n_stages([r for r in runs if r["method"] == method], paper), method)
        arm.update(task=task, file=path.name, config_overrides=overrides, paper_mean_episodes_per_stage=paper)
        arms[arm_name(path) + ("" if method == "coher" or "coher" not in methods else f" {method}")] = arm
    return arms


def stage_breakdown(paths: list[Path]) -> dict:
    """The document `analyze stages --out` writes: every arm of every input. Raises AnalysisError."""
    arms: dict[str, dict] = {}
    for path in paths:
        if not path.exists():
            raise AnalysisError(f"{path}: no such file or directory")
        arms.update(arms_of(path))
    if not arms:
        raise AnalysisError("no runs through the stages (COHER, or HGG / CHER with stage_shifts) in "
                            + ", ".join(str(p) for p in paths))
    papers = {json.dumps(a["paper_mean_episodes_per_stage"]) for a in arms.values()}
    return {"benchmark": "stage_breakdown",
            "episode_counting": "training episodes of T steps; test rollouts not counted",
            "paper_mean_episodes_per_stage": json.loads(papers.pop()) if len(papers) == 1 else None,
            "arms": arms}


def summary_lines(doc: dict) -> list[str]:
    """One line per arm (median per stage, with the runs still on it), the paper's means first."""

    def cell(s: dict) -> str:
        text = f"{s['median']:,.0f} ({s['passed']})" if s["passed"] else "-"
        return text + (f" +{len(s['unfinished'])} on it" if s["unfinished"] else "")

    lines = []
    if doc["paper_mean_episodes_per_stage"]:
        lines.append(f"{'paper (mean)':>18}: " + " / ".join(f"{m:,.0f}" for m in doc["paper_mean_episodes_per_stage"]))
    for name, arm in doc["arms"].items():
        lines.append(f"{name:>18}: median per stage (runs that passed it) " + " / ".join(cell(s) for s in arm["stages"]))
    largest = {n: max(a["stages"], key=lambda s: s.get("share_of_mean_total", -1)) for n, a in doc["arms"].items()}
    # stages counted from 0, as every coher-kit message, option and figure counts them
    parts = [f"{n} stage {s['stage_index']} {s['share_of_mean_total']:.0%}"
             for n, s in largest.items() if "share_of_mean_total" in s]
    lines.append(f"stages: {len(doc['arms'])} arms; largest share of the mean total: {', '.join(parts) or '-'}")
    return lines
