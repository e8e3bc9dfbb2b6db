"""Compare forks of a run (benchmarks/fork_run.py) with the control: the source's own continuation.

Run: python benchmarks/compare_forks.py CONTROL_RUN FORK_RUN [FORK_RUN ...] [--window 500]
     [--out benchmarks/results/compare_forks.json]

For every run, from the fork's episode on (the `forked` event of the first fork): the episodes to
the next shift (or to the end of the stage's data so far) and the mean test success of the stage in
windows of `window` episodes. The control must hold the fork's checkpoint episode in its metrics.
Writes a JSON file and prints one line per run.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def summarise(run: Path, start: int, window: int) -> dict:
    from coher_kit.train.rundir import RunDir

    rows = [r for r in RunDir(run, None).read_metrics() if int(r["episodes"]) > start]
    stage = int(rows[0]["stage"]) if rows else None
    on_stage = [r for r in rows if int(r["stage"]) == stage]
    shift = next((int(e["episodes"]) for e in RunDir.events_of(run)
                  if e.get("event") in ("shift", "passed") and int(e["episodes"]) > start), None)
    last = int(on_stage[-1]["episodes"]) if on_stage else start
    windows = []
    for lo in range(start, last, window):
        vals = [float(r["success"]) for r in on_stage if lo < int(r["episodes"]) <= lo + window]
        if vals:
            windows.append({"episodes": [lo, lo + window], "mean_success": round(sum(vals) / len(vals), 3), "evaluations": len(vals)})
    return {"run": str(run), "stage": stage, "next_shift_at": shift,
            "episodes_to_next_shift": None if shift is None else shift - start,
            "last_episodes": last,
            "last_success": float(on_stage[-1]["success"]) if on_stage else None, "windows": windows}


def main() -> None:
    from coher_kit._fs import write_atomic
    from coher_kit.train.rundir import RunDir

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("control", type=Path)
    ap.add_argument("forks", type=Path, nargs="+")
    ap.add_argument("--window", type=int, default=500)
    ap.add_argument("--out", type=Path, default=REPO / "benchmarks" / "results" / "compare_forks.json")
    args = ap.parse_args()
    forked = [e for e in RunDir.events_of(args.forks[0]) if e.get("event") == "forked"]
    if not forked:
        raise SystemExit(f"{args.forks[0]}: no 'forked' event; make forks with benchmarks/fork_run.py")
    start = int(forked[-1]["episodes"])
    result = {"benchmark": "compare_forks", "fork_episode": start, "window": args.window, "runs": []}
    for run, changed in [(args.control, {})] + [
            (f, next((e["changed"] for e in RunDir.events_of(f) if e.get("event") == "forked"), None)) for f in args.forks]:
        if changed is None:
            raise SystemExit(f"{run}: no 'forked' event; make forks with benchmarks/fork_run.py")
        s = {**summarise(run, start, args.window), "changed": changed}
        result["runs"].append(s)
        ws = " ".join(f"{w['mean_success']:.2f}" for w in s["windows"])
        label = ", ".join(f"{k}={b}" for k, (_a, b) in changed.items()) or "control"
        done = f"next shift after {s['episodes_to_next_shift']}" if s["next_shift_at"] else \
            f"no shift yet ({s['last_episodes'] - start} episodes, success {s['last_success']})"
        print(f"compare_forks: {label}: from {start}, {done}; mean success per {args.window}: {ws}")
    write_atomic(args.out, json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
