"""Draw the README's curriculum picture: the stage each run was on against its training episodes.

Run: python scripts/plot_stage_progress.py [--out docs/push_fast_stages.png]

From the committed results files of the `fast` recipe on push.yaml (seeds 0-19; each run records
the training episodes of its stage shifts, the last one its pass), one step line per seed: the run
trains on stage 1, moves to the next stage at each shift and ends where it passed the last. The
paper's median COHER run (20,450 episodes, 40 seeds) and the median of these runs are marked.
Success curves themselves need the run directories (`metrics.csv`), which git does not keep.
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
FILES = ("bench_sample_efficiency_n3s50r60hgg1.json", "bench_sample_efficiency_n3s50r60hgg1_heldout.json")
PAPER_MEDIAN = 20450  # the paper's Table 1, FetchPush, COHER, 40 seeds


def shifts_of(files=FILES) -> dict[int, list[int]]:
    """{seed: training episodes at each shift, the pass last} of the passed runs."""
    out = {}
    for name in files:
        doc = json.loads((REPO / "benchmarks" / "results" / name).read_text())
        out.update({r["seed"]: r["shift_episodes"] for r in doc["runs"] if r["status"] == "passed"})
    return dict(sorted(out.items()))


def draw(out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = shifts_of()
    fig, ax = plt.subplots(figsize=(8, 3.2), dpi=110)
    for seed, shifts in runs.items():
        xs = [0] + [e for e in shifts for _ in (0, 1)]
        ys = [1] + [s for i in range(len(shifts)) for s in (i + 1, i + 2)]
        ax.plot(xs, ys, color="tab:blue", alpha=0.45, lw=1.2)
    median = statistics.median(s[-1] for s in runs.values())
    ax.axvline(median, color="tab:blue", ls="--", lw=1.2, label=f"median of these {len(runs)} runs: {median:,.0f}")
    ax.axvline(PAPER_MEDIAN, color="tab:red", ls="--", lw=1.2, label=f"the paper's median COHER run: {PAPER_MEDIAN:,}")
    ax.set_yticks([1, 2, 3, 4, 5], ["stage 1\nopen table", "stage 2", "stage 3", "stage 4", "passed"])
    ax.set_xlabel("training episodes (100 steps each; test rollouts not counted)")
    ax.set_xlim(0, PAPER_MEDIAN * 1.05)
    ax.set_title("push.yaml with the fast recipe: each seed's stage shifts", fontsize=10)
    ax.legend(loc="upper left", fontsize=8, frameon=False)
    ax.set_ylim(0.6, 5.4)
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, metadata={"Software": None})
    plt.close(fig)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "push_fast_stages.png")
    print(f"wrote {draw(ap.parse_args().out)}")


if __name__ == "__main__":
    main()
