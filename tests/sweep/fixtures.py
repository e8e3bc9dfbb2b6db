"""Run directories with known numbers, in the trainer's format (coher_kit/train/rundir.py)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

FIELDS = ("episodes", "env_steps", "stage", "stage_name", "success")


def make_run(root: Path, method: str, seed: int, shifts: list[int] | None, stages: int = 4,
             episodes: int | None = None, task: str = "push", every: int = 50) -> Path:
    """A run that shifted at `shifts` (training episodes; the last one passes the last stage),
    or never finished (shifts=None: stopped by the budget at `episodes`)."""
    d = root / method / f"seed_{seed}"
    d.mkdir(parents=True)
    (d / "run.json").write_text(json.dumps({"format": 1, "task": task, "task_sha256": "0" * 64,
                                            "method": method, "seed": seed}))
    end = shifts[-1] if shifts else episodes
    stage = 0 if method == "coher" else stages - 1
    rows, bounds = [], list(shifts or [])
    for e in range(every, end + 1, every):
        at_shift = e in bounds
        rows.append({"episodes": e, "env_steps": e * 100, "stage": stage, "stage_name": f"s{stage}",
                     "success": 0.95 if at_shift else 0.3})
        if at_shift and stage < stages - 1:
            stage += 1
    with open(d / "metrics.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS)
        w.writeheader()
        w.writerows(rows)
    first = 0 if method == "coher" else stages - 1
    shift_list = [{"episodes": e, "from_stage": first + i, "to_stage": None if i == len(bounds) - 1 else first + i + 1,
                   "success": 0.95} for i, e in enumerate(bounds)]
    (d / "summary.json").write_text(json.dumps({
        "task": task, "method": method, "seed": seed, "result": "passed" if shifts else "budget",
        "episodes": end, "shifts": shift_list}))
    return d
