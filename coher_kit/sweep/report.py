"""`coher-kit report`: the paper's Table 1 and Fig. 3/4 for our runs, next to the paper's numbers.

Writes into OUT: table1.csv, stats.json, fig_success.{png,svg} (Fig. 3a/4a: success curves with the
stage shifts marked), fig_episodes.{png,svg} (Fig. 3b/4b: episodes to solve per run with mean and
median lines), fig_stages.{png,svg} (Fig. 3c/4c: episodes per stage), report.md and report.html.
"""

from __future__ import annotations

import dataclasses
import io
import json
from pathlib import Path

from coher_kit._fs import write_atomic
from coher_kit.sweep.runs import RunRecord, find_runs
from coher_kit.sweep.stats import PAPER_TABLE1, describe_setting_values, median_all_text, method_stats, rank_sum, setting_differences, stage_means

SHIFT_COLOURS = ("tab:orange", "tab:brown", "tab:purple", "tab:pink", "tab:olive")
METHOD_ORDER = ("coher", "her", "hgg", "cher")


def _methods(runs: list[RunRecord]) -> list[str]:
    present = {r.method for r in runs}
    return [m for m in METHOD_ORDER if m in present] + sorted(present - set(METHOD_ORDER))


def _save(fig, out: Path, stem: str) -> list[Path]:
    """Write the figure as PNG and SVG (atomically) and close it."""
    import matplotlib.pyplot as plt

    paths = []
    for ext in ("png", "svg"):
        buf = io.BytesIO()
        fig.savefig(buf, format=ext, dpi=120, bbox_inches="tight", metadata={"Date": None} if ext == "svg" else None)
        paths.append(write_atomic(out / f"{stem}.{ext}", buf.getvalue()))
    plt.close(fig)
    return paths


def _strip(ax, x: int, vals: list, colour: str, label_lines: bool) -> None:
    """Values as jittered dots at x with their mean (dashed) and median (solid) lines."""
    import numpy as np

    if not vals:
        return
    ax.scatter(x + np.linspace(-0.15, 0.15, len(vals)), vals, color=colour, s=18, zorder=3)
    ax.hlines(np.mean(vals), x - 0.3, x + 0.3, colors="black", linestyles="dashed", label="mean" if label_lines else None)
    ax.hlines(np.median(vals), x - 0.3, x + 0.3, colors="black", label="median" if label_lines else None)


def _showcase(runs: list[RunRecord], method: str) -> RunRecord | None:
    """The paper's choice: the worst solved run for coher/her, the best solved run otherwise
    (falling back to the longest run when none solved)."""
    mine = [r for r in runs if r.method == method]
    solved = [r for r in mine if r.solved]
    if solved:
        pick = max if method in ("coher", "her") else min
        return pick(solved, key=lambda r: r.episodes_to_solve)
    return max(mine, key=lambda r: r.episodes, default=None)


def plot_success(runs, out: Path) -> list[Path]:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for k, m in enumerate(_methods(runs)):
        colour = f"C{k}"
        for r in runs:
            if r.method == m and r.curve:
                ax.plot([c[0] for c in r.curve], [c[1] for c in r.curve], color=colour, alpha=0.15, lw=0.8)
        show = _showcase(runs, m)
        if show is None or not show.curve:
            continue
        ax.plot([c[0] for c in show.curve], [c[1] for c in show.curve], color=colour, lw=1.8,
                label=f"{m} (seed {show.seed})")
        for i, e in enumerate(show.shift_episodes[:-1] if show.solved else show.shift_episodes):
            y = max((c[1] for c in show.curve if c[0] == e), default=None)
            ax.plot([e], [y if y is not None else 1.0], "o", color=SHIFT_COLOURS[i % len(SHIFT_COLOURS)], ms=7,
                    label="stage shift" if k == 0 and i == 0 else None)
    ax.set_xlabel("training episodes")
    ax.set_ylabel("test success rate")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title("success rate (bold: worst solved run of coher/her, best of the others)")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)
    return _save(fig, out, "fig_success")


def plot_episodes(runs, out: Path) -> list[Path]:
    import matplotlib.pyplot as plt

    methods, labels = _methods(runs), []
    fig, ax = plt.subplots(figsize=(6, 4))
    labelled = False
    for k, m in enumerate(methods):
        vals = [r.episodes_to_solve for r in runs if r.method == m and r.solved]
        _strip(ax, k, vals, f"C{k}", label_lines=bool(vals) and not labelled)
        labelled = labelled or bool(vals)
        unsolved = sum(r.method == m and not r.solved for r in runs)
        labels.append(f"{m}\n({unsolved} unsolved)" if unsolved else m)
    ax.set_xticks(range(len(methods)), labels)
    ax.set_ylabel("episodes to pass the curriculum")
    if labelled:
        ax.legend(fontsize=8)
    return _save(fig, out, "fig_episodes")


def plot_stages(runs, out: Path, method: str = "coher") -> list[Path]:
    import matplotlib.pyplot as plt

    per = [r.episodes_per_stage() for r in runs if r.method == method]
    n = max((len(p) for p in per), default=0)
    fig, ax = plt.subplots(figsize=(6, 4))
    for i in range(n):
        _strip(ax, i, [p[i] for p in per if len(p) > i], f"C{i}", label_lines=False)
    names = next((r.stage_names for r in runs if r.method == method and r.stage_names), ())
    # stages numbered from 0 with their names, as in metrics.csv, messages and --stage
    ax.set_xticks(range(n), [f"stage {i}\n{names[i]}" if i < len(names) else f"stage {i}" for i in range(n)])
    ax.set_ylabel(f"episodes in the stage ({method})")
    return _save(fig, out, "fig_stages")


def _fmt(x, digits=0):
    return "-" if x is None else f"{x:,.{digits}f}"


def build_report(paths, out: str | Path) -> dict:
    """Read runs under `paths`, write every artefact into `out`, return the statistics (with
    `warnings`: the run directories counted once because they are one run)."""
    import matplotlib

    matplotlib.use("Agg")
    warnings: list[str] = []
    runs = find_runs(paths, warn=warnings.append)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    methods = _methods(runs)
    tasks = sorted({r.task for r in runs})
    table = [method_stats(runs, m) for m in methods]
    pairs = [(a, b) for i, a in enumerate(methods) for b in methods[i + 1 :]]  # coher first
    tests = [t for a, b in pairs for censored in (False, True) if (t := rank_sum(runs, a, b, censored))]
    doc = {
        "tasks": tasks,
        "runs": [{"path": str(r.path), "method": r.method, "seed": r.seed, "status": r.status,
                  "episodes": r.episodes, "episodes_to_solve": r.episodes_to_solve,
                  "shift_episodes": list(r.shift_episodes)} for r in runs],
        "table1": [dataclasses.asdict(s) for s in table],
        "rank_sum": [dataclasses.asdict(t) for t in tests],
        "episodes_per_stage_mean": {m: stage_means(runs, m) for m in methods if m == "coher"},
        # runs of one method trained with different settings: {method: {key: {value: seeds}}}
        "setting_differences": setting_differences(runs),
        "paper": {t: PAPER_TABLE1[t] for t in tasks if t in PAPER_TABLE1},
        "warnings": warnings,
    }
    write_atomic(out / "stats.json", json.dumps(doc, indent=2) + "\n")
    csv_lines = ["method,runs,solved,mean,median,std,min,max,unsolved_seeds,median_all_runs,median_all_runs_exact"]
    csv_lines += [f"{s.method},{s.runs},{s.solved},{_fmt(s.mean, 2).replace(',', '')},{_fmt(s.median, 1).replace(',', '')},"
                  f"{_fmt(s.std, 2).replace(',', '')},{s.min if s.min is not None else '-'},{s.max if s.max is not None else '-'},"
                  f"{' '.join(map(str, s.unsolved_seeds))},{_fmt(s.median_all, 1).replace(',', '')},"
                  f"{str(s.median_all_exact).lower()}" for s in table]
    write_atomic(out / "table1.csv", "\n".join(csv_lines) + "\n")
    figs = plot_success(runs, out) + plot_episodes(runs, out) + plot_stages(runs, out)
    md = _markdown(doc, table, tests, tasks)
    write_atomic(out / "report.md", md)
    write_atomic(out / "report.html", _html(md))
    doc["files"] = [str(p) for p in [out / "stats.json", out / "table1.csv", *figs, out / "report.md", out / "report.html"]]
    return doc


def _markdown(doc, table, tests, tasks) -> str:
    lines = [f"# coher-kit report: {', '.join(tasks)}", "",
             "Episodes are training episodes of T steps over all stages (test rollouts not counted), "
             "until the last stage's test success reached its delta. Runs that never got there are "
             "counted as unsolved, not dropped. Mean, median, std, min and max are of the solved runs; "
             "\"median, all runs\" counts each unsolved run at the episodes it played, a lower bound "
             "(\"≥\" where the true median depends on how long those runs would still need).", "",
             "| method | runs | solved | mean | median | std (ddof=1) | min | max | unsolved seeds | median, all runs |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for s in table:
        med_all = median_all_text(s.median_all, s.median_all_exact, _fmt, "≥ ")
        lines.append(f"| {s.method} | {s.runs} | {s.solved} | {_fmt(s.mean)} | {_fmt(s.median)} | {_fmt(s.std)} | "
                     f"{_fmt(s.min)} | {_fmt(s.max)} | {', '.join(map(str, s.unsolved_seeds)) or '-'} | {med_all} |")
    if tests:
        lines += ["", "Wilcoxon rank-sum (scipy.stats.ranksums) on episodes to solve:", "",
                  "| a | b | runs used | statistic | p (two-sided) | p (a < b) |", "|---|---|---|---|---|---|"]
        for t in tests:
            used = "all; unsolved ranked last" if t.censored else "solved only"
            lines.append(f"| {t.a} | {t.b} | {used} | {t.statistic:.3f} | {t.p_two_sided:.4g} | {t.p_a_less:.4g} |")
    for method, keys in doc["setting_differences"].items():
        lines += ["", f"**Warning: the {method} runs were not all trained with the same settings:**", ""]
        lines += [f"- `{k}`: {describe_setting_values(vals)}" for k, vals in keys.items()]
    for task, paper in doc["paper"].items():
        lines += ["", f"## The paper's numbers ({task}, COHER paper Table 1)", "",
                  "| method | seeds | mean | median | std |", "|---|---|---|---|---|"]
        for m in ("coher", "her"):
            p = paper[m]
            lines.append(f"| {m} (paper) | {p['seeds']} | {p['mean']:,} | {p['median']:,} | {p['std']:,} |")
        lines.append(f"\nPaper: rank-sum COHER < HER p = {paper['p_coher_lt_her']}; mean episodes per stage "
                     f"(COHER): {', '.join(map(str, paper['episodes_per_stage_coher']))}.")
    ours = doc["episodes_per_stage_mean"].get("coher")
    if ours:
        lines.append(f"\nOurs: mean episodes per stage (COHER): {', '.join(f'{x:.1f}' for x in ours)}.")
    lines += ["", "![success](fig_success.png)", "", "![episodes](fig_episodes.png)", "", "![stages](fig_stages.png)", ""]
    return "\n".join(lines)


def _html(md: str) -> str:
    import markdown

    body = markdown.markdown(md, extensions=["tables"])
    return ("<!doctype html><html><head><meta charset='utf-8'><title>coher-kit report</title>"
            "<style>table{border-collapse:collapse}td,th{border:1px solid #999;padding:3px 8px}</style>"
            f"</head><body>\n{body}\n</body></html>\n")
