"""Where a run's wall time goes, per stage and per part of the loop (the run's `timing.json`).

Parts (seconds of wall time spent inside each, measured with time.perf_counter around the call):

* `acting`: playing the training episodes (the env copies and the policy's forward passes); with
  `overlap_updates` the previous round's gradient batches run meanwhile and are not counted apart;
* `updates`: the gradient batches and target updates run in the main thread;
* `normaliser`: the observation normaliser's updates from replayed batches (one per episode);
* `replay`: storing the round's episodes (and EBP's energies);
* `hgg`: HGG's goal selection (the matching) and its pool of achieved trajectories;
* `evaluation`: the test rollouts;
* `checkpoints`: writing checkpoints (the replay buffer included);
* `other` (in the table only): the rest of the wall time (metrics, TensorBoard, the best policy).

Timing only reads the clock: it changes no number of a run. It is kept in the checkpoints, so a
resumed run goes on counting.
"""

from __future__ import annotations

import contextlib
import threading
import time

PARTS = ("acting", "updates", "normaliser", "replay", "hgg", "evaluation", "checkpoints")


class PartClock:
    """Seconds per (stage, part), accumulated over a run (all its sessions)."""

    def __init__(self, seconds: dict | None = None, clock=time.perf_counter):
        self.seconds: dict[int, dict[str, float]] = {int(k): dict(v) for k, v in (seconds or {}).items()}
        self._clock = clock
        self._open = False  # nested spans count once, in the outer part
        self._thread = threading.get_ident()  # spans of other threads (the overlapped learner) are not counted

    @contextlib.contextmanager
    def part(self, stage: int, name: str):
        if name not in PARTS:
            raise ValueError(f"unknown part '{name}' (one of {', '.join(PARTS)})")
        if self._open or threading.get_ident() != self._thread:
            yield
            return
        self._open = True
        t0 = self._clock()
        try:
            yield
        finally:
            self._open = False
            per = self.seconds.setdefault(int(stage), {})
            per[name] = per.get(name, 0.0) + (self._clock() - t0)

    def state_dict(self) -> dict:
        return {str(k): dict(v) for k, v in self.seconds.items()}

    def table(self, stage_names: list[str], wall_by_stage: dict[int, float] | None = None) -> dict:
        """{'stages': [{stage, name, parts: {part: s}, share: {part: fraction}}], 'total': {...}}; with
        each stage's wall time given, 'other' is what the parts leave of it."""
        rows, total = [], {}
        for stage in sorted(self.seconds):
            parts = {p: round(self.seconds[stage].get(p, 0.0), 3) for p in PARTS}
            if wall_by_stage is not None and stage in wall_by_stage:
                parts["other"] = round(max(0.0, wall_by_stage[stage] - sum(parts.values())), 3)
            s = sum(parts.values())
            rows.append({"stage": stage, "name": stage_names[stage] if stage < len(stage_names) else str(stage),
                         "seconds": round(s, 3), "parts": parts,
                         "share": {p: round(v / s, 4) if s > 0 else 0.0 for p, v in parts.items()}})
            for p, v in parts.items():
                total[p] = round(total.get(p, 0.0) + v, 3)
        s = sum(total.values())
        return {"stages": rows, "total": {"seconds": round(s, 3), "parts": total,
                                          "share": {p: round(v / s, 4) if s > 0 else 0.0 for p, v in total.items()}}}


def wall_by_stage(metrics: list[dict]) -> dict[int, float]:
    """Each stage's wall time from the metrics rows (wall_s at each evaluation, the stage evaluated)."""
    out: dict[int, float] = {}
    last = 0.0
    for row in metrics:
        w = float(row["wall_s"])
        out[int(row["stage"])] = out.get(int(row["stage"]), 0.0) + max(0.0, w - last)
        last = w
    return out
