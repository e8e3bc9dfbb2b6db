"""Arms against a baseline, from per-seed records: `coher-kit results compare`.

An arm is a cell of a records file, (task, recipe, method), written `task/recipe/method` and
optionally labelled (`G-add=pick_and_place_final_add/fast/coher`). Arms may come from several
records files (the generated-curricula experiment compares its runs with Table 1's hand-written
cell). Per arm: the runs, the solved ones and their median, the Kaplan-Meier median with its 95%
interval; and against the baseline, the one-sided Wilcoxon rank-sum (does the arm need fewer
episodes? unsolved runs ranked last, tied) over finished runs and the one-sided log-rank test over
every run, each family Holm-adjusted over the arms compared (Holm 1979, "A simple sequentially
rejective multiple test procedure", Scand. J. Statist. 6).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from coher_kit._fs import write_atomic
from coher_kit.sweep.stats import kaplan_meier, log_rank, rank_sum
from coher_kit.sweep.table1 import KEY, RecordsError, _as_run, _num, _p, _seed_text, load_records


class ArmError(RecordsError):
    """An arm that is malformed, named twice or not in the records: a bad option value."""


@dataclasses.dataclass(frozen=True)
class ArmSpec:
    label: str
    task: str
    recipe: str
    method: str

    @property
    def cell(self) -> str:
        return f"{self.task}/{self.recipe}/{self.method}"


def parse_arm(text: str, where: str) -> ArmSpec:
    """'[LABEL=]task/recipe/method' -> ArmSpec (label: the cell itself when none is given)."""
    label, _, cell = text.rpartition("=")
    parts = cell.split("/")
    if len(parts) != 3 or not all(p.strip() for p in parts) or (_ and not label.strip()) or "|" in text:
        raise ArmError(f"{where}: '{text}' is not an arm: write [LABEL=]TASK/RECIPE/METHOD, "
                           "for example H=pick_and_place/fast/coher")
    task, recipe, method = (p.strip() for p in parts)
    return ArmSpec(label.strip() or cell.strip(), task, recipe, method)


def holm(ps: list[float | None]) -> list[float | None]:
    """Holm's step-down adjustment of the p-values given; None (or NaN) is no test, left out of the
    count m and returned as None."""
    ps = [None if p is None or not np.isfinite(p) else float(p) for p in ps]
    idx = sorted((i for i, p in enumerate(ps) if p is not None), key=lambda i: ps[i])
    m, out, running = len(idx), list(ps), 0.0
    for rank, i in enumerate(idx):
        running = max(running, min(1.0, (m - rank) * ps[i]))
        out[i] = running
    return out


@dataclasses.dataclass(frozen=True)
class ArmRow:
    label: str
    cell: str
    runs: int  # finished: passed or stopped at the cap
    solved: int
    unfinished: int
    median_solved: float | None
    km_median: float | None
    km_ci: tuple[float | None, float | None]
    seeds: tuple[int, ...]
    episodes: tuple[tuple[int, str, int], ...]  # (seed, status, episodes) per run
    rank_sum_p: float | None = None  # one-sided: this arm needs fewer episodes than the baseline
    rank_sum_p_holm: float | None = None
    log_rank_p: float | None = None  # one-sided: this arm solves faster
    log_rank_p_holm: float | None = None


def compare(records: list[dict], baseline: ArmSpec, arms: list[ArmSpec], seeds: list[int] | None = None) -> list[ArmRow]:
    """The baseline's row, then one per arm with its tests against the baseline."""
    labels = [baseline.label, *(a.label for a in arms)]
    if len(set(labels)) != len(labels):
        dup = next(x for x in labels if labels.count(x) > 1)
        raise ArmError(f"--arm: the label '{dup}' is given twice (every --baseline and --arm label must differ)")

    def runs_of(spec: ArmSpec, option: str):
        mine = [r for r in records if (r["task"], r["recipe"], r["method"]) == (spec.task, spec.recipe, spec.method)
                and (seeds is None or int(r["seed"]) in seeds)]
        if not mine:
            known = sorted({f"{r['task']}/{r['recipe']}/{r['method']}" for r in records})
            raise ArmError(f"{option} {spec.label}: no records of {spec.cell}"
                               f"{' for the seeds asked' if seeds is not None else ''} (the records hold "
                               f"{', '.join(known) or 'none'})")
        return [dataclasses.replace(_as_run(r), method=spec.label) for r in sorted(mine, key=lambda r: int(r["seed"]))]

    def row(spec: ArmSpec, runs) -> ArmRow:
        finished = [r for r in runs if r.status != "stopped"]
        solved = [r.episodes_to_solve for r in runs if r.status == "passed"]
        km = kaplan_meier(runs)
        return ArmRow(spec.label, spec.cell, len(finished), len(solved), len(runs) - len(finished),
                      float(np.median(solved)) if solved else None, km.median, (km.ci_low, km.ci_high),
                      tuple(r.seed for r in runs), tuple((r.seed, r.status, r.episodes) for r in runs))

    base = runs_of(baseline, "--baseline")
    rows, rs_p, lr_p = [row(baseline, base)], [], []
    for spec in arms:
        mine = runs_of(spec, "--arm")
        finished = [x for x in mine + base if x.status != "stopped"]
        rs = rank_sum(finished, spec.label, baseline.label, censored=True)
        lr = log_rank(mine, base, spec.label, baseline.label)
        rs_p.append(None if rs is None else rs.p_a_less)
        lr_p.append(None if lr is None else lr.p_a_faster)
        rows.append(row(spec, mine))
    rs_h, lr_h = holm(rs_p), holm(lr_p)
    return [rows[0], *(dataclasses.replace(r, rank_sum_p=a, rank_sum_p_holm=b, log_rank_p=c, log_rank_p_holm=d)
                       for r, a, b, c, d in zip(rows[1:], rs_p, rs_h, lr_p, lr_h))]


def cap_of(records: list[dict], row: ArmRow, seeds: list[int] | None) -> list[int | None]:
    """The declared caps of the records behind a row."""
    task, recipe, method = row.cell.split("/")
    return [r.get("cap") for r in records if (r["task"], r["recipe"], r["method"]) == (task, recipe, method)
            and (seeds is None or int(r["seed"]) in seeds)]


def markdown(rows: list[ArmRow]) -> str:
    lines = ["| arm | cell | finished | solved | unfinished | median (solved) | Kaplan-Meier median [95% CI] | "
             f"rank-sum p (fewer than {rows[0].label}) [Holm] | log-rank p (faster) [Holm] | seeds |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for i, r in enumerate(rows):
        lo, hi = r.km_ci
        km = "-" if r.km_median is None else f"{_num(r.km_median)} [{_num(lo)}, {'∞' if hi is None else _num(hi)}]"
        rs = "baseline" if i == 0 else f"{_p(r.rank_sum_p)} [{_p(r.rank_sum_p_holm)}]"
        lr = "baseline" if i == 0 else f"{_p(r.log_rank_p)} [{_p(r.log_rank_p_holm)}]"
        lines.append(f"| {r.label} | {r.cell} | {r.runs} | {r.solved} | {r.unfinished} | {_num(r.median_solved)} | "
                     f"{km} | {rs} | {lr} | {_seed_text(r.seeds)} |")
    return "\n".join(lines) + "\n"


def write_compare(files: list[Path], baseline: ArmSpec, arms: list[ArmSpec], seeds: list[int] | None,
                  out: Path, name: str) -> tuple[list[Path], str]:
    """NAME.md and NAME.json in `out` (atomically); returns the paths and the Markdown."""
    records: list[dict] = []
    where: dict[tuple, Path] = {}
    for f in files:
        if not f.exists():
            raise RecordsError(f"{f}: no such records file")
        for r in load_records(f):
            key = tuple(r[k] for k in KEY)
            if key in where:
                raise RecordsError(f"{f}: the run {'/'.join(map(str, key))} is also in {where[key]}: each run counts once")
            where[key] = f
            records.append(r)
    rows = compare(records, baseline, arms, seeds)
    text = markdown(rows)
    caps = {r.label: sorted({c for c in cap_of(records, r, seeds) if c is not None}) for r in rows}
    if len({tuple(c) for c in caps.values() if c}) > 1:
        text += ("\nThe arms' caps differ (" + "; ".join(f"{k}: {', '.join(f'{c:,}' for c in v)}" for k, v in caps.items() if v)
                 + "): an unsolved run is ranked after every solved one of the other arms, fair only if each cap is "
                   "above the other arms' solves.\n")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise RecordsError(f"--out {out}: cannot make the directory ({e.strerror or e})") from None
    doc = {"sources": [f.name for f in files], "baseline": baseline.label, "seeds": seeds,
           "arms": [dataclasses.asdict(r) for r in rows]}
    try:
        return [write_atomic(out / f"{name}.json", json.dumps(doc, indent=1, allow_nan=False) + "\n"),
                write_atomic(out / f"{name}.md", text)], text
    except OSError as e:
        raise RecordsError(f"--out {out}: cannot write {name}.json / {name}.md ({e.strerror or e})") from None
