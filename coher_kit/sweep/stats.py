"""Table 1 statistics over runs and the Wilcoxon rank-sum test (scipy)."""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
from scipy import stats

from coher_kit.sweep.runs import RunRecord

# COHER paper, Table 1 and section V (episodes to pass the whole curriculum / the last stage).
PAPER_TABLE1 = {
    "pick_and_place": {
        "coher": {"mean": 22101, "median": 18800, "std": 9301, "seeds": 20},
        "her": {"mean": 50502, "median": 31850, "std": 54767, "seeds": 20},
        "p_coher_lt_her": 0.000954,
        "episodes_per_stage_coher": [6411.29, 2575.81, 7948.39, 5216.13],
    },
    "push": {
        "coher": {"mean": 21287, "median": 20450, "std": 4196, "seeds": 40},
        "her": {"mean": 28594, "median": 27050, "std": 10032, "seeds": 40},
        "p_coher_lt_her": 0.01441,
        "episodes_per_stage_coher": [5810.25, 2332.05, 3453.85, 9741.03],
    },
}


@dataclasses.dataclass(frozen=True)
class MethodStats:
    method: str
    runs: int
    solved: int
    mean: float | None
    median: float | None
    std: float | None  # sample standard deviation (ddof = 1), as a table of 20-40 seeds reports
    min: int | None
    max: int | None
    unsolved_seeds: tuple[int, ...]
    # The median over every run, not only the solved ones. An unsolved run (unfinished, or stopped at
    # its budget) needed at least the episodes it has played, so it counts as that lower bound. When
    # the median stays the same with those runs counted as never solving (infinity), it is exact;
    # otherwise the true median is at least median_all. A median of solved runs only is biased low
    # whenever the slow runs are the ones still going.
    median_all: float | None
    median_all_exact: bool


def method_stats(runs: list[RunRecord], method: str) -> MethodStats:
    mine = [r for r in runs if r.method == method]
    done = np.array([r.episodes_to_solve for r in mine if r.solved], dtype=float)
    n = len(done)
    return MethodStats(
        method=method, runs=len(mine), solved=n,
        mean=float(done.mean()) if n else None,
        median=float(np.median(done)) if n else None,
        std=float(done.std(ddof=1)) if n > 1 else None,
        min=int(done.min()) if n else None, max=int(done.max()) if n else None,
        unsolved_seeds=tuple(r.seed for r in mine if not r.solved),
        **_median_all(mine),
    )


def median_all_text(value, exact: bool, fmt=str, ge: str = ">= ") -> str:
    """A `median_all` as text, with `ge` in front where it is only a lower bound."""
    return fmt(value) if exact else f"{ge}{fmt(value)}"


def _median_all(mine: list[RunRecord]) -> dict:
    if not mine:
        return {"median_all": None, "median_all_exact": True}
    low = np.array([r.episodes_to_solve if r.solved else r.episodes for r in mine], dtype=float)
    high = np.array([r.episodes_to_solve if r.solved else np.inf for r in mine], dtype=float)
    lo, hi = float(np.median(low)), float(np.median(high))
    return {"median_all": lo, "median_all_exact": lo == hi}


@dataclasses.dataclass(frozen=True)
class RankSum:
    a: str
    b: str
    statistic: float
    p_two_sided: float
    p_a_less: float  # one-sided: a needs fewer episodes than b
    censored: bool  # True: unsolved runs counted as worse than every solved run


def rank_sum(runs: list[RunRecord], a: str, b: str, censored: bool) -> RankSum | None:
    """Wilcoxon rank-sum of episodes to solve between methods a and b.

    censored=False uses solved runs only. censored=True ranks every unsolved run above every
    solved one (it needed more episodes than its budget), which is what a rank test can do with
    runs that never finished; ties among them are ties.
    """

    def values(m):
        return [r.episodes_to_solve if r.solved else math.inf for r in runs if r.method == m and (censored or r.solved)]

    xa, xb = values(a), values(b)
    if not xa or not xb:
        return None
    two = stats.ranksums(xa, xb)
    less = stats.ranksums(xa, xb, alternative="less")
    return RankSum(a, b, float(two.statistic), float(two.pvalue), float(less.pvalue), censored)


def stage_means(runs: list[RunRecord], method: str = "coher") -> list[float]:
    """Mean training episodes per stage over the runs that passed that stage."""
    per = [r.episodes_per_stage() for r in runs if r.method == method]
    n = max((len(p) for p in per), default=0)
    return [float(np.mean([p[i] for p in per if len(p) > i])) for i in range(n)]


def setting_differences(runs: list[RunRecord]) -> dict[str, dict[str, dict[str, list[int]]]]:
    """Per method, the settings whose values differ between its runs: {method: {key: {value: seeds}}}.

    Compares each run's config (config.yaml with the changes of its resumes); the seed and the
    fields that never change the numbers (SAME_NUMBERS_FIELDS) are left out, and a key that an
    older run lacks counts as its default. Runs without a config.yaml are skipped. The learner of
    each session (`learner`: the CPU with torch's CPU capability, or the GPU; machine.json and the
    resume events) is compared instead of `device`, which `auto` leaves open, and so is `collector`
    when a run learned on a GPU: there the thread and the process collector act on different
    devices and give different numbers. Runs that do not record their learner are left out of
    that comparison."""
    import json

    from coher_kit.train.config import comparable_settings

    def settings(r: RunRecord) -> dict:
        gpu = any(t.startswith("cuda") for t in r.learners or ())
        out = comparable_settings(r.config)
        if gpu:  # every session's, as a resume may have changed it
            out["collector"] = ", ".join(r.collectors)
        if r.learners is not None:  # where it ran, which `device: auto` or `cpu` does not say
            out["learner"] = ", ".join(r.learners)
            out.pop("device", None)
        return out

    out: dict[str, dict[str, dict[str, list[int]]]] = {}
    for method in sorted({r.method for r in runs}):
        mine = [(r.seed, settings(r)) for r in runs if r.method == method and r.config is not None]
        for k in sorted({k for _, have in mine for k in have}):
            seen: dict[str, list[int]] = {}
            for seed, have in mine:
                if k in have:  # `learner` and `collector` only where the run says / where they count
                    seen.setdefault(json.dumps(have[k]), []).append(seed)
            if len(seen) > 1:
                out.setdefault(method, {})[k] = {v: sorted(seeds) for v, seeds in sorted(seen.items())}
    return out


def describe_setting_values(values: dict[str, list[int]]) -> str:
    """One setting's values and the seeds of each, as the report and the console print them:
    `1 (seeds 1); 2 (seeds 0, 2)`."""
    return "; ".join(f"{v} (seeds {', '.join(map(str, seeds))})" for v, seeds in values.items())


# --- censored runs: Kaplan-Meier and the log-rank test (scipy.stats.ecdf / logrank) -------------


@dataclasses.dataclass(frozen=True)
class KaplanMeier:
    """The Kaplan-Meier estimate of episodes to solve, where a run that stopped unsolved (at its
    cap, or unfinished) is censored at the episodes it played: it needed more than those.

    median: the first episode count where the estimated share still unsolved is <= 0.5; None when
    it never gets there (fewer than half solved before the last censoring). ci_low / ci_high: the
    95% interval of the median from the log-log pointwise band of the survival function
    (Brookmeyer-Crowley); None where the band does not reach 0.5 within the data.
    """

    runs: int
    solved: int
    median: float | None
    ci_low: float | None
    ci_high: float | None

    @property
    def solved_share(self) -> float | None:
        return self.solved / self.runs if self.runs else None


def _censored(runs: list[RunRecord]):
    solved = [float(r.episodes_to_solve) for r in runs if r.solved]
    open_ = [float(r.episodes) for r in runs if not r.solved]
    return stats.CensoredData(uncensored=solved, right=open_)


def _first_at_or_below_half(times: np.ndarray, surv: np.ndarray) -> float | None:
    hit = np.nonzero(surv <= 0.5 + 1e-12)[0]
    return float(times[hit[0]]) if hit.size else None


def kaplan_meier(runs: list[RunRecord], confidence: float = 0.95) -> KaplanMeier:
    """Kaplan-Meier median (with its interval) of the runs' episodes to solve."""
    solved = sum(r.solved for r in runs)
    if not solved:
        return KaplanMeier(len(runs), 0, None, None, None)
    sf = stats.ecdf(_censored(runs)).sf
    times = sf.quantiles
    median = _first_at_or_below_half(times, sf.probabilities)
    with np.errstate(divide="ignore", invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # undefined where S is 0 or 1 (filled below)
        band = sf.confidence_interval(confidence, method="log-log")
    # undefined where S is 0 or 1: the band is S itself there (a censoring before the first solve,
    # S = 1, bounds nothing; the last solve, S = 0, bounds from below)
    low = np.where(np.isnan(band.low.probabilities), sf.probabilities, band.low.probabilities)
    high = np.nan_to_num(band.high.probabilities, nan=1.0)
    return KaplanMeier(len(runs), solved, median, _first_at_or_below_half(times, low),
                       _first_at_or_below_half(times, high))


@dataclasses.dataclass(frozen=True)
class LogRank:
    a: str
    b: str
    statistic: float
    p_two_sided: float
    p_a_faster: float  # one-sided: a solves at a higher rate than b (fewer episodes)


def log_rank(a_runs: list[RunRecord], b_runs: list[RunRecord], a: str, b: str) -> LogRank | None:
    """The log-rank test of episodes to solve between two groups of runs, censored runs included.
    None when a group is empty, no run of either solved, or the test is undefined (scipy gives NaN
    when one group has no run at risk at any solve: every run of it stopped before the first)."""
    if not a_runs or not b_runs or not any(r.solved for r in [*a_runs, *b_runs]):
        return None
    x, y = _censored(a_runs), _censored(b_runs)
    with np.errstate(invalid="ignore", divide="ignore"):  # NaN where undefined: None below
        two = stats.logrank(x, y)
        faster = stats.logrank(x, y, alternative="greater")  # scipy: x's failure (solve) rate is greater
    if not (np.isfinite(two.pvalue) and np.isfinite(faster.pvalue)):
        return None
    return LogRank(a, b, float(two.statistic), float(two.pvalue), float(faster.pvalue))
