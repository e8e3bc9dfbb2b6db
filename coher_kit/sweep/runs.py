"""Read finished or unfinished run directories (the trainer's format, coher_kit/train/rundir.py)."""

from __future__ import annotations

import csv
import dataclasses
import json
from pathlib import Path

from coher_kit.train.rundir import RunDir, RunDirError, session_configs


class RunReadError(ValueError):
    """A directory that is not a readable coher-kit run."""


@dataclasses.dataclass(frozen=True)
class RunRecord:
    """What the report needs of one run. episodes_to_solve is None when the run never finished."""

    path: Path
    task: str
    method: str
    seed: int
    status: str  # "passed", "budget", "running" (no summary yet)
    episodes: int
    episodes_to_solve: int | None
    shift_episodes: tuple[int, ...]  # training episodes at each stage shift (and at the final pass)
    curve: tuple[tuple[int, float, int], ...]  # (episodes, test success, stage) per evaluation
    task_sha256: str | None = None  # sha256 of the curriculum text the run trained on (run.json)
    config: dict | None = None  # its config now: config.yaml with the changes of every resume
    # the learner of each session (machine.json, then each resume), as `learner_text` writes it;
    # None for a run from before machine.json recorded it
    learners: tuple[str, ...] | None = None
    # the collector of each session in order (repeats dropped): it changes the numbers on a GPU
    collectors: tuple[str, ...] = ()
    stage_names: tuple[str, ...] = ()  # stages.json: index i is stage i (0-based, as everywhere)

    @property
    def key(self) -> tuple[str, str | None, str, int]:
        """What makes two run directories the same run: task (and its file), method, seed."""
        return (self.task, self.task_sha256, self.method, self.seed)

    def outcome(self) -> tuple:
        """What the report reads of a run: two copies of one run agree on all of it."""
        return (self.status, self.episodes, self.episodes_to_solve, self.shift_episodes)

    @property
    def solved(self) -> bool:
        return self.episodes_to_solve is not None

    def episodes_per_stage(self) -> list[int]:
        """Training episodes spent in each stage that was passed, in order."""
        out, prev = [], 0
        for e in self.shift_episodes:
            out.append(e - prev)
            prev = e
        return out


def episodes_to_solve(status: str, shifts, episodes: int) -> int | None:
    """Training episodes to pass the last stage (its shift), None for a run that did not pass."""
    return (shifts[-1] if shifts else episodes) if status == "passed" else None


def _json(path: Path) -> dict:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        raise RunReadError(f"{path}: unreadable ({e})") from None
    if not isinstance(data, dict):
        raise RunReadError(f"{path}: not a JSON object")
    return data


def read_run(path: str | Path) -> RunRecord:
    path = Path(path)
    if not (path / "run.json").is_file():
        raise RunReadError(f"{path}: not a coher-kit run directory (no run.json)")
    ident = _json(path / "run.json")
    summary = _json(path / "summary.json") if (path / "summary.json").is_file() else None
    curve = []
    try:
        rows = RunDir.metrics_of(path)
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        raise RunReadError(f"{path / 'metrics.csv'}: unreadable ({e})") from None
    for row in rows:
        try:
            curve.append((int(row["episodes"]), float(row["success"]), int(row["stage"])))
        except (KeyError, ValueError, TypeError):
            raise RunReadError(f"{path / 'metrics.csv'}: malformed row {row}") from None
    events = _events(path)
    if summary is None:  # unfinished (running or stopped): the shifts it made so far
        shifts = [int(ev["episodes"]) for ev in events if ev.get("event") == "shift"]
        status, episodes = "running", (curve[-1][0] if curve else 0)
    else:
        try:
            status, episodes = str(summary["result"]), int(summary["episodes"])
            shifts = [int(s["episodes"]) for s in summary.get("shifts", [])]
        except (KeyError, TypeError, ValueError, AttributeError) as e:
            raise RunReadError(f"{path / 'summary.json'}: not a run summary (bad or missing {e})") from None
    try:
        method, seed = str(ident["method"]), int(ident["seed"])
    except (KeyError, TypeError, ValueError) as e:
        raise RunReadError(f"{path / 'run.json'}: not a run record (bad or missing {e})") from None
    config, collectors = None, ()
    if (path / "config.yaml").is_file():
        import yaml

        try:
            stored = yaml.safe_load((path / "config.yaml").read_text()) or {}
        except yaml.YAMLError as e:
            raise RunReadError(f"{path / 'config.yaml'}: unreadable ({e})") from None
        from coher_kit.train.config import TrainConfig

        sessions = session_configs(stored, events)
        config = sessions[-1]
        default = TrainConfig.model_fields["collector"].default
        collectors = tuple(dict.fromkeys(str(c.get("collector", default)) for c in sessions))
    return RunRecord(
        path=path, task=str(ident.get("task", "?")), method=method, seed=seed,
        status=status, episodes=episodes, episodes_to_solve=episodes_to_solve(status, shifts, episodes),
        shift_episodes=tuple(shifts), curve=tuple(curve), task_sha256=ident.get("task_sha256"), config=config,
        learners=_learners(path, events), collectors=collectors, stage_names=_stage_names(path),
    )


def _stage_names(path: Path) -> tuple[str, ...]:
    if not (path / "stages.json").is_file():
        return ()
    try:
        return tuple(str(s["name"]) for s in json.loads((path / "stages.json").read_text()))
    except (OSError, ValueError, KeyError, TypeError):
        return ()


def learner_text(machine: dict) -> str | None:
    """Where a session computed, as far as it changes the numbers: the CPU with torch's CPU
    capability (AVX2 and AVX-512 products differ in their last bits), or the GPU by name with the
    host's CPU capability (the process collector acts on the CPU there). None when the record does
    not say (machine.json of an older run)."""
    device = machine.get("learner_device")
    if not isinstance(device, str):
        return None
    capability = machine.get("torch_cpu_capability") or "?"
    if device.startswith("cuda"):
        return f"cuda ({machine.get('gpu') or 'GPU'}; CPU {capability})"
    return f"{device} ({capability})"


def _learners(path: Path, events: list[dict]) -> tuple[str, ...] | None:
    """The learner of each session in order (repeats dropped), "unknown" for a session whose
    record does not say; None when no session says."""
    first = _json(path / "machine.json") if (path / "machine.json").is_file() else {}
    resumes = [ev.get("machine") for ev in events if ev.get("event") == "resumed"]
    found = [learner_text(m) if isinstance(m, dict) else None for m in [first, *resumes]]
    if all(t is None for t in found):
        return None
    return tuple(dict.fromkeys(t or "unknown" for t in found))


def _events(path: Path) -> list[dict]:
    try:
        return RunDir.events_of(path)
    except RunDirError as e:
        raise RunReadError(str(e)) from None


ERR_SAME_SEED = (
    "{a} and {b} are both {method} seed {seed} of '{task}' but disagree ({what}); a seed counts once: "
    "give one of them"
)
WARN_SAME_SEED = "{b} is a copy of {a} ({method} seed {seed} of '{task}'): counted once"


def find_runs(paths, warn=None) -> list[RunRecord]:
    """Every run under the given directories (a run directory itself, or a sweep's tree).

    Two directories of one run (task, method, seed: a copy, or a sweep and its run given together)
    count once, with warn(message) naming both; RunReadError when the two disagree on what the
    report reads (status, episodes, shifts), since either could be the result."""
    runs: dict[tuple, RunRecord] = {}
    for r in _all_runs(paths):
        first = runs.get(r.key)
        if first is None:
            runs[r.key] = r
            continue
        fields = dict(task=r.task, method=r.method, seed=r.seed, a=first.path, b=r.path)
        if first.outcome() != r.outcome():
            what = (f"{first.status} at {first.episodes} episodes, shifts {list(first.shift_episodes)} vs "
                    f"{r.status} at {r.episodes}, shifts {list(r.shift_episodes)}")
            raise RunReadError(ERR_SAME_SEED.format(what=what, **fields))
        if warn is not None:
            warn(WARN_SAME_SEED.format(**fields))
    return sorted(runs.values(), key=lambda r: (r.method, r.seed, str(r.path)))


def _all_runs(paths) -> list[RunRecord]:
    runs, seen = [], set()
    for p in map(Path, paths):
        if not p.exists():
            raise RunReadError(f"{p}: no such directory")
        # below a sweep directory, dot-directories (a gather's scratch copies) are not runs
        candidates = [p] if (p / "run.json").is_file() else sorted(
            q.parent for q in p.rglob("run.json") if not any(part.startswith(".") for part in q.relative_to(p).parts))
        if not candidates:
            raise RunReadError(f"{p}: holds no coher-kit run (no run.json below it)")
        for c in candidates:
            if c.resolve() not in seen:
                seen.add(c.resolve())
                runs.append(read_run(c))
    return sorted(runs, key=lambda r: (str(r.path), r.method, r.seed))
