"""Per-seed result records that outlive their run directories, and Table 1 built from them.

A records file (JSON) holds one record per (task, recipe, method, seed): its status, episode
counts, shifts, wall time, the machine and the code it ran on, and its test-success curve. Run
directories are working state and may be deleted; the records file is what gets committed, and
the table, the statistics and the figures are computed from it alone.

`collect` adds or updates records from run directories: a record is replaced only by one of the
same run that got further (more episodes, or finished), so collecting an older copy never loses
a result. `table` groups the records into cells (task, recipe, method) and gives per cell the
runs, the solved ones, their median, the Kaplan-Meier median with its interval, and per (task,
recipe) the COHER-vs-HER rank-sum (unsolved runs ranked last) and log-rank tests.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from coher_kit._fs import write_atomic
from coher_kit.sweep.runs import RunRecord, find_runs
from coher_kit.sweep.stats import PAPER_TABLE1, kaplan_meier, log_rank

FORMAT = 1
KEY = ("task", "recipe", "method", "seed")


class RecordsError(ValueError):
    """A records file that cannot be used; the message names the file and what is wrong."""


def _run_facts(path: Path) -> dict:
    """The machine, code revision and wall time a run directory recorded (what exists of them)."""
    def read(name: str) -> dict:
        try:
            data = json.loads((path / name).read_text())
        except (OSError, ValueError):
            return {}
        return data if isinstance(data, dict) else {}

    machine, versions, summary, run = read("machine.json"), read("versions.json"), read("summary.json"), read("run.json")
    metrics_wall = None
    rows = (path / "metrics.csv").read_text().splitlines() if (path / "metrics.csv").is_file() else []
    if len(rows) > 1:
        header = rows[0].split(",")
        if "wall_s" in header:
            try:
                metrics_wall = float(rows[-1].split(",")[header.index("wall_s")])
            except (ValueError, IndexError):
                metrics_wall = None
    events = []
    if (path / "events.jsonl").is_file():
        for line in (path / "events.jsonl").read_text().splitlines():
            try:
                ev = json.loads(line)
            except ValueError:
                continue
            if isinstance(ev, dict):
                events.append(ev)
    if any(ev.get("event") == "forked" for ev in events):
        # a fork's setup files are its source's: the code and host that trained it are in its own events
        versions = next((ev["versions"] for ev in reversed(events) if isinstance(ev.get("versions"), dict)), versions)
        machine = machine or next((ev["machine"] for ev in reversed(events) if isinstance(ev.get("machine"), dict)), {})
    return {"wall_s": summary.get("wall_s", metrics_wall), "cpu": machine.get("cpu_model"),
            "cpu_capability": machine.get("torch_cpu_capability"),
            "git_revision": versions.get("git_revision"), "git_dirty": versions.get("git_dirty"),
            "recipe": run.get("recipe")}


def record_of(run: RunRecord, recipe: str | None, cap: int | None, date: str) -> dict:
    """The record of one run. status: passed, budget (stopped at its cap) or stopped (unfinished)."""
    facts = _run_facts(run.path)
    recipe = recipe or facts.pop("recipe", None)
    facts.pop("recipe", None)
    if recipe is None:
        raise RecordsError(f"{run.path}: the run does not say its recipe; name it with --recipe")
    status = run.status if run.status in ("passed", "budget") else "stopped"
    # the kernels of a CPU learner: the same maths with other last bits, so a replay needs them
    facts["cpu_linear"] = (run.config or {}).get("cpu_linear")
    return {"task": run.task, "recipe": recipe, "method": run.method, "seed": run.seed, "status": status,
            "episodes": run.episodes, "episodes_to_solve": run.episodes_to_solve, "cap": cap,
            "shift_episodes": list(run.shift_episodes), **facts, "recorded": date,
            "curve": [[e, round(s, 4), st] for e, s, st in run.curve]}


def load_records(path: Path) -> list[dict]:
    """The records of a records file (none when it does not exist)."""
    if not path.exists():
        return []
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        raise RecordsError(f"{path}: not a readable records file ({e})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT or not isinstance(doc.get("runs"), list):
        raise RecordsError(f"{path}: not a coher-kit records file (format {FORMAT} with a 'runs' list)")
    for i, r in enumerate(doc["runs"]):
        missing = [k for k in (*KEY, "status", "episodes") if k not in r]
        if r.get("status") == "passed" and r.get("episodes_to_solve") is None:
            missing.append("episodes_to_solve (it passed)")
        if missing:
            raise RecordsError(f"{path}: runs[{i}] lacks {', '.join(missing)}")
    return doc["runs"]


def _further(new: dict, old: dict) -> bool:
    """Whether `new` is a later state of the same run than `old`."""
    if old["status"] != "stopped":
        return False  # a finished run is final
    return new["status"] != "stopped" or new["episodes"] > old["episodes"]


def merge(records: list[dict], new: list[dict]) -> tuple[list[dict], list[str]]:
    """records with `new` added; returns them sorted by key and a line per change."""
    by_key = {tuple(r[k] for k in KEY): r for r in records}
    changes = []
    for r in new:
        key = tuple(r[k] for k in KEY)
        old = by_key.get(key)
        if old is None or _further(r, old):
            by_key[key] = r
            changes.append(f"{'added' if old is None else 'updated'} {'/'.join(map(str, key))}: {r['status']} "
                           f"at {r['episodes']:,} episodes")
    return [by_key[k] for k in sorted(by_key, key=lambda k: tuple(map(str, k[:3])) + (k[3],))], changes


def collect(paths: list[Path], into: Path, recipe: str | None, cap: int | None, date: str) -> list[str]:
    """Add the runs under `paths` to the records file `into` (atomically); the changes made."""
    old = load_records(into)
    runs = find_runs(paths)
    records, changes = merge(old, [record_of(r, recipe, cap, date) for r in runs])
    write_atomic(into, json.dumps({"format": FORMAT, "runs": records}, indent=1) + "\n")
    return changes


# --- the table ---------------------------------------------------------------------------------


def _as_run(r: dict) -> RunRecord:
    solved = r["episodes_to_solve"] if r["status"] == "passed" else None
    return RunRecord(Path("."), r["task"], r["method"], int(r["seed"]), r["status"], int(r["episodes"]), solved,
                     tuple(r.get("shift_episodes", ())), ())


@dataclasses.dataclass(frozen=True)
class Cell:
    task: str
    recipe: str
    method: str
    runs: int  # finished: passed or stopped at the cap
    solved: int
    stopped: int  # unfinished (censored before the cap)
    median_solved: float | None
    km_median: float | None
    km_ci: tuple[float | None, float | None]
    seeds: tuple[int, ...]
    solved_seeds: tuple[int, ...]
    paper_median: int | None


def cells(records: list[dict]) -> list[Cell]:
    order = {"coher": 0, "her": 1, "hgg": 2, "cher": 3}
    groups: dict[tuple[str, str, str], list[dict]] = {}
    for r in records:
        groups.setdefault((r["task"], r["recipe"], r["method"]), []).append(r)
    out = []
    for (task, recipe, method), rs in sorted(groups.items(), key=lambda kv: (kv[0][0], kv[0][1] != "paper", kv[0][1],
                                                                             order.get(kv[0][2], 9), kv[0][2])):
        finished = [r for r in rs if r["status"] != "stopped"]
        solved = [r["episodes_to_solve"] for r in rs if r["status"] == "passed"]
        km = kaplan_meier([_as_run(r) for r in rs])
        paper = PAPER_TABLE1.get(task, {}).get(method, {}).get("median") if recipe == "paper" else None
        out.append(Cell(task, recipe, method, len(finished), len(solved), len(rs) - len(finished),
                        float(np.median(solved)) if solved else None, km.median, (km.ci_low, km.ci_high),
                        tuple(sorted(int(r["seed"]) for r in rs)),
                        tuple(sorted(int(r["seed"]) for r in rs if r["status"] == "passed")), paper))
    return out


def coher_vs_her(records: list[dict], a: str = "coher", b: str = "her") -> list[dict]:
    """Per (task, recipe) with both methods: rank-sum over finished runs (unsolved ranked last)
    and log-rank over every run (censored ones included)."""
    from coher_kit.sweep.stats import rank_sum

    out = []
    for task, recipe in sorted({(r["task"], r["recipe"]) for r in records}):
        mine = [r for r in records if (r["task"], r["recipe"]) == (task, recipe)]
        xa = [_as_run(r) for r in mine if r["method"] == a]
        xb = [_as_run(r) for r in mine if r["method"] == b]
        if not xa or not xb:
            continue
        finished = [x for x in xa + xb if x.status != "stopped"]
        rs = rank_sum(finished, a, b, censored=True)
        lr = log_rank(xa, xb, a, b)
        out.append({"task": task, "recipe": recipe, "a": a, "b": b,
                    "rank_sum_p_a_less": None if rs is None else rs.p_a_less,
                    "rank_sum_p_two_sided": None if rs is None else rs.p_two_sided,
                    "log_rank_p_a_faster": None if lr is None else lr.p_a_faster,
                    "log_rank_p_two_sided": None if lr is None else lr.p_two_sided,
                    "paper_p_a_less": PAPER_TABLE1.get(task, {}).get("p_coher_lt_her") if recipe == "paper" else None})
    return out


def _seed_text(seeds: tuple[int, ...]) -> str:
    """0-4 for a contiguous range, else the list."""
    if len(seeds) > 2 and list(seeds) == list(range(seeds[0], seeds[-1] + 1)):
        return f"{seeds[0]}-{seeds[-1]}"
    return ", ".join(map(str, seeds))


def _num(x) -> str:
    return "-" if x is None else f"{x:,.0f}"


def _p(x) -> str:
    return "-" if x is None else f"{x:.3g}"


def markdown(table: list[Cell], pairs: list[dict]) -> str:
    lines = ["| task | recipe | method | finished | solved | unfinished | median (solved) | Kaplan-Meier median [95% CI] "
             "| paper median | seeds |", "|---|---|---|---|---|---|---|---|---|---|"]
    for c in table:
        lo, hi = c.km_ci
        km = "-" if c.km_median is None else f"{_num(c.km_median)} [{_num(lo)}, {'∞' if hi is None else _num(hi)}]"
        seeds = _seed_text(c.seeds)
        lines.append(f"| {c.task} | {c.recipe} | {c.method} | {c.runs} | {c.solved} | {c.stopped} | "
                     f"{_num(c.median_solved)} | {km} | {_num(c.paper_median)} | {seeds} |")
    if pairs:
        lines += ["", "| task | recipe | test | rank-sum p (coher < her) | log-rank p (coher faster) | paper p |",
                  "|---|---|---|---|---|---|"]
        for t in pairs:
            lines.append(f"| {t['task']} | {t['recipe']} | {t['a']} vs {t['b']} | {_p(t['rank_sum_p_a_less'])} | "
                         f"{_p(t['log_rank_p_a_faster'])} | {_p(t['paper_p_a_less'])} |")
    return "\n".join(lines) + "\n"


def write_table(records_file: Path, out: Path) -> list[Path]:
    """table1.md and table1.json (and the episodes figure per task) from a records file."""
    records = load_records(records_file)
    if not records:
        raise RecordsError(f"{records_file}: no records")
    table, pairs = cells(records), coher_vs_her(records)
    out.mkdir(parents=True, exist_ok=True)
    doc = {"source": records_file.name, "cells": [dataclasses.asdict(c) for c in table], "tests": pairs}
    paths = [write_atomic(out / "table1.json", json.dumps(doc, indent=1) + "\n"),
             write_atomic(out / "table1.md", markdown(table, pairs))]
    return paths + _figures(records, out)


def _figures(records: list[dict], out: Path) -> list[Path]:
    """Per task: success curves of every run (Fig. 3a/4a) and episodes to solve per cell (Fig. 3b/4b)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from coher_kit.sweep.report import _save

    paths = []
    for task in sorted({r["task"] for r in records}):
        mine = [r for r in records if r["task"] == task]
        labels = sorted({(r["recipe"], r["method"]) for r in mine}, key=lambda k: (k[0] != "paper", k))
        fig, ax = plt.subplots(figsize=(8, 4))
        for i, lab in enumerate(labels):
            for r in (r for r in mine if (r["recipe"], r["method"]) == lab and r.get("curve")):
                e, s = zip(*[(p[0], p[1]) for p in r["curve"]])
                ax.plot(e, s, color=f"C{i}", alpha=0.5, lw=0.8, label=f"{lab[0]} {lab[1]}")
        handles = {h.get_label(): h for h in ax.get_lines()}
        ax.legend(handles.values(), handles.keys(), fontsize=8)
        ax.set_xlabel("training episodes")
        ax.set_ylabel("test success")
        ax.set_title(task)
        paths += _save(fig, out, f"fig_success_{task}")
        fig, ax = plt.subplots(figsize=(8, 4))
        for i, lab in enumerate(labels):
            rs = [r for r in mine if (r["recipe"], r["method"]) == lab]
            solved = [r["episodes_to_solve"] for r in rs if r["status"] == "passed"]
            open_ = [r["episodes"] for r in rs if r["status"] != "passed"]
            ax.scatter([i] * len(solved), solved, color=f"C{i}", s=18, zorder=3)
            ax.scatter([i] * len(open_), open_, color=f"C{i}", marker="^", facecolors="none", s=24, zorder=3)
        ax.set_xticks(range(len(labels)), [f"{a}\n{b}" for a, b in labels])
        ax.set_ylabel("episodes to solve (triangles: unsolved, at least)")
        ax.set_title(task)
        paths += _save(fig, out, f"fig_episodes_{task}")
    return paths
