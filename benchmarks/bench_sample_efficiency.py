"""Sample efficiency: training episodes until every stage is passed, per seed, COHER vs HER.

Run: python benchmarks/bench_sample_efficiency.py [--curriculum curricula/push.yaml]
     [--methods coher,her] [--seeds 0-2] [--max-episodes 60000] [--workers 1] [--recipe fast|paper] [--config FILE]
     [--runs-root runs/bench_sample_efficiency] [--out benchmarks/results/bench_sample_efficiency.json]

A long benchmark (hours per seed on a laptop CPU for push.yaml): run it in the background. It is
a `coher-kit sweep` (ordinary run directories under <runs-root>/<curriculum>/<method>/seed_<s>), so
a killed benchmark continues with the same command, and the statistics are the report's
(coher_kit.sweep.stats). An "episode" is one training episode of T steps on any stage (test
rollouts are not counted); the paper counts the same way (Table 1, Fig. 3/4).

runs/ is not kept by git, so a fresh checkout has none of the run directories behind an existing
--out file. The runs recorded there (same curriculum file name, recipe and --config overrides, a
requested method and seed) whose directory is not under --runs-root are carried over into the new
file and its statistics, marked "recorded_earlier": true; a run directory on disk always replaces
its earlier record. So `--seeds 2` can add a seed to a file that holds seeds 0 and 1.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--curriculum", type=Path, default=REPO / "curricula" / "push.yaml")
    ap.add_argument("--methods", default="coher,her")
    ap.add_argument("--seeds", default="0-2")
    ap.add_argument("--max-episodes", type=int, default=60000)
    ap.add_argument("--workers", type=int, default=1, help="runs in parallel (each uses num_envs worker processes)")
    ap.add_argument("--recipe", default="fast", help="the recipe of every run (coher-kit recipes)")
    ap.add_argument("--config", type=Path, default=None, help="config overrides for every run, over the recipe")
    ap.add_argument("--runs-root", type=Path, default=REPO / "runs" / "bench_sample_efficiency")
    ap.add_argument("--out", type=Path, default=REPO / "benchmarks" / "results" / "bench_sample_efficiency.json")
    ap.add_argument("--collect", action="store_true", help="only write the results of the runs as they are now")
    return ap.parse_args(argv)


def train(args: argparse.Namespace, methods: list[str], seeds: list[int], out: Path, profile: str) -> bool:
    """Run (or continue) the sweep; True when it was interrupted (every run saved a checkpoint)."""
    from coher_kit.sweep.sweep import run_sweep

    extra = (["--recipe", args.recipe, "--max-episodes", str(args.max_episodes)]
             + (["--config", str(args.config.resolve())] if args.config else []))
    try:
        run_sweep(args.curriculum.resolve(), methods, seeds, out, args.workers, extra=extra, runtime=profile)
    except KeyboardInterrupt:
        return True
    return False


def config_differs(r, recipe: str, profile: str, overrides: dict, task: str | None = None,
                   robot: str | None = None) -> dict:
    """Settings of a run (config.yaml + resumes) that differ from the requested ones (recipe, with
    its values for the curriculum's `task` on its `robot`, runtime profile, --config): {key: [run's, requested]}."""
    from coher_kit.train.api import compose_config
    from coher_kit.train.config import comparable_settings

    budget_and_device = ("max_episodes", "device")
    cfg = compose_config(recipe, profile, overrides, task=task, robot=robot, method=r.method, seed=r.seed)[0]
    want = comparable_settings(cfg.model_dump(mode="json"), budget_and_device)
    have = comparable_settings(r.config or {}, budget_and_device)
    return {k: [have[k], v] for k, v in want.items() if have[k] != v}


def run_entry(r, recipe: str, profile: str, overrides: dict, task: str | None = None, robot: str | None = None) -> dict:
    """One run on disk as the results file records it."""
    return {"method": r.method, "seed": r.seed, "status": r.status, "episodes": r.episodes,
            "curriculum_sha256": r.task_sha256,
            "config_differs": config_differs(r, recipe, profile, overrides, task, robot),
            "shift_episodes": list(r.shift_episodes),
            # episodes spent on each stage passed so far (the paper's Fig. 3c/4c)
            "episodes_per_stage": r.episodes_per_stage(),
            "stage": r.curve[-1][2] if r.curve else 0, "last_success": r.curve[-1][1] if r.curve else None,
            # the host it started on (its episodes/s depend on it); None for runs from before machine.json
            "machine": run_machine(r.path),
            # a run made with `coher-kit fork`: where its first episodes come from
            "forked_from": run_fork(r.path)}


def results_doc(args: argparse.Namespace, methods: list[str], seeds: list[int], runs: list, earlier: list,
                profile: str, overrides: dict, file_sha: str) -> dict:
    """The results file: statistics over the runs on disk and those recorded earlier, each run."""
    from coher_kit.curriculum.loader import load_curriculum
    from coher_kit.sweep.stats import PAPER_TABLE1, method_stats
    from coher_kit.train.rundir import library_versions, machine_info

    cur = load_curriculum(args.curriculum)
    kind, robot = cur.task, cur.robot
    records = runs + [rec for rec, _ in earlier]  # every run of the statistics
    unfinished = [r for r in runs if r.status == "running"]
    paper = PAPER_TABLE1.get(args.curriculum.stem)
    return {
        "benchmark": "bench_sample_efficiency", "curriculum": args.curriculum.name, "max_episodes": args.max_episodes,
        "curriculum_sha256": file_sha,
        "recipe": args.recipe, "runtime": profile,
        "config_overrides": overrides,
        "complete": len(runs) + len(earlier) == len(methods) * len(set(seeds))
        and not unfinished and all(e["status"] != "running" for _, e in earlier),
        "methods": {m: dataclasses.asdict(method_stats(records, m)) for m in methods},
        "runs": sorted([run_entry(r, args.recipe, profile, overrides, kind, robot) for r in runs] + [e for _, e in earlier],
                       key=lambda e: (methods.index(e["method"]), e["seed"])),
        "paper": paper,
        # the targets: first the paper's median, then half of it
        "targets": {m: {"match_paper_median": paper[m]["median"], "goal_half_of_it": paper[m]["median"] / 2}
                    for m in methods if m in (paper or {})},
        "episode_counting": "training episodes of T steps, all stages; test rollouts not counted",
        "versions": library_versions(),
        # the host of this collection; each run's own host is in its run directory (machine.json)
        "machine": machine_info(),
    }


def median_text(s: dict) -> str:
    """A method's median, with the median of all runs beside the solved ones' while some are unsolved."""
    from coher_kit.sweep.stats import median_all_text

    if s["solved"] == s["runs"]:
        return f"median {s['median']} episodes (solved {s['runs']}/{s['runs']})"
    # the solved runs' median is biased low while the slow runs are still going: say both
    all_runs = median_all_text(s["median_all"], s["median_all_exact"])
    solved = f"of the solved ones {s['median']}" if s["solved"] else "none solved yet"
    return f"median of all runs {all_runs} episodes, {solved} (solved {s['solved']}/{s['runs']})"


def summary_line(result: dict, runs: list, earlier: list, curriculum_name: str, file_sha: str) -> str:
    """The one line printed: medians, unfinished, earlier and forked runs, and warnings."""
    records = runs + [rec for rec, _ in earlier]
    line = "; ".join(f"{m} {median_text(s)}" for m, s in result["methods"].items())
    if any(r.status == "running" for r in runs):
        line += "; unfinished: " + ", ".join(
            f"{r['method']} seed {r['seed']} at {r['episodes']} episodes (stage {r['stage']}, shifts {r['shift_episodes']})"
            for r in result["runs"] if r["status"] == "running")
    if earlier:
        line += "; recorded earlier (no run directory here): " + ", ".join(
            f"{e['method']} seed {e['seed']}" for _, e in earlier)
    forks = [r for r in result["runs"] if r.get("forked_from")]
    if forks:
        line += "; forked: " + ", ".join(
            f"{r['method']} seed {r['seed']} from {Path(str(r['forked_from']['run'])).name} at "
            f"{r['forked_from']['episodes']} episodes" for r in forks)
    other = sorted(f"{r.method} seed {r.seed}" for r in records if r.task_sha256 != file_sha)
    if other:
        line += f"; WARNING: trained on another version of {curriculum_name}: " + ", ".join(other)
    differ = [(f"{r['method']} seed {r['seed']}", r["config_differs"]) for r in result["runs"] if r["config_differs"]]
    if differ:
        line += "; WARNING: settings differ from the requested ones: " + ", ".join(
            f"{who} ({', '.join(f'{k}: run {a}, requested {b}' for k, (a, b) in d.items())})" for who, d in differ)
    return line


def main(argv: list[str] | None = None) -> None:
    from coher_kit._fs import write_atomic
    from coher_kit.sweep.runs import find_runs
    from coher_kit.sweep.sweep import parse_seeds
    from coher_kit.train.config import load_overrides
    from coher_kit.train.runtime import choose_profile
    from coher_kit.train.rundir import task_sha256

    args = parse_args(argv)
    methods, seeds = args.methods.split(","), parse_seeds(args.seeds)
    out = args.runs_root / args.curriculum.stem
    profile = choose_profile(runs=args.workers)  # the runtime profile of the new runs
    interrupted = False if args.collect else train(args, methods, seeds, out, profile)
    runs = [r for r in find_runs([out]) if r.method in methods and r.seed in seeds] if out.is_dir() else []
    # which version of the file each run trained on (run.json holds the sha256 of its curriculum text)
    file_sha = task_sha256(args.curriculum.read_text())
    # and with which settings: a run started (or resumed) with other ones is flagged, not mixed in silently
    overrides = load_overrides(args.config) if args.config else {}
    earlier = earlier_runs(args.out, args.curriculum.name, args.recipe, overrides, methods, seeds,
                           on_disk={(r.method, r.seed) for r in runs})
    result = results_doc(args, methods, seeds, runs, earlier, profile, overrides, file_sha)
    write_atomic(args.out, json.dumps(result, indent=2) + "\n")
    line = summary_line(result, runs, earlier, args.curriculum.name, file_sha)
    print(f"bench_sample_efficiency {args.curriculum.name}: {line} -> {args.out}")
    if interrupted:
        sys.exit("bench_sample_efficiency: interrupted; every run saved a checkpoint, the same command continues")


def run_machine(run_dir: Path) -> dict | None:
    try:
        return json.loads((run_dir / "machine.json").read_text())
    except (OSError, ValueError):
        return None


def run_fork(run_dir: Path) -> dict | None:
    """{run, checkpoint, episodes, changed} of the `forked` event of a run made by `coher-kit fork`, else None."""
    from coher_kit.train.rundir import RunDir

    for ev in RunDir.events_of(run_dir):  # find_runs has read them already: a bad line was reported there
        if ev.get("event") == "forked":
            return {"run": ev.get("from_run"), "checkpoint": ev.get("checkpoint"), "episodes": ev.get("episodes"),
                    "changed": ev.get("changed")}
    return None


def earlier_runs(out: Path, curriculum_name: str, recipe: str, overrides: dict, methods: list[str], seeds: list[int],
                 on_disk: set[tuple[str, int]]) -> list:
    """The runs of an existing results file that this one keeps: (RunRecord for the statistics,
    its entry marked recorded_earlier). Only from a file of the same curriculum file name, recipe
    (a file written before recipes: paper) and --config overrides (files written before the
    overrides were recorded are taken as they are), for a requested method and seed whose run
    directory is not on disk."""
    from coher_kit.sweep.runs import RunRecord, episodes_to_solve

    if not out.is_file():
        return []
    try:
        old = json.loads(out.read_text())
    except ValueError as e:
        sys.exit(f"bench_sample_efficiency: {out}: not a results file ({e}); move it away or pick another --out")
    if (old.get("curriculum") != curriculum_name or old.get("recipe", "paper") != recipe
            or old.get("config_overrides", overrides) != overrides):
        return []
    kept = []
    for e in old.get("runs", []):
        if e["method"] not in methods or e["seed"] not in seeds or (e["method"], e["seed"]) in on_disk:
            continue
        shifts = tuple(e["shift_episodes"])
        rec = RunRecord(path=out, task=curriculum_name, method=e["method"], seed=e["seed"], status=e["status"],
                        episodes=e["episodes"], episodes_to_solve=episodes_to_solve(e["status"], shifts, e["episodes"]),
                        shift_episodes=shifts, curve=((e["episodes"], e["last_success"], e["stage"]),)
                        if e.get("last_success") is not None else (), task_sha256=e.get("curriculum_sha256"))
        kept.append((rec, dict(e, recorded_earlier=True)))
    return kept


if __name__ == "__main__":
    main()
