"""Fork a training run at one of its checkpoints with some settings changed: an A/B test of one stage.

The fork gets the source's setup files, its metrics and events up to the checkpoint, and that one
checkpoint as its `latest`; its config.yaml is the source's with the changed values, and its
events.jsonl records a `forked` event (source, checkpoint, changed keys, library versions). The
source is only read. A resumed run gives the numbers of the run that never stopped, so the source's
own continuation past the checkpoint is the control: the two differ only in the changed settings,
from that episode on. Continue the fork with `coher-kit train CURRICULUM --run-dir DEST --resume`.
The method and the seed cannot change (they are the run's identity).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import yaml

from coher_kit.analysis import AnalysisError

SETUP_FILES = ("run.json", "config.yaml", "curriculum.yaml", "curriculum.resolved.json", "stages.json", "versions.json")
HISTORY_FILES = ("metrics.csv", "events.jsonl")
IDENTITY_KEYS = ("method", "seed")


def parse_sets(items: list[str]) -> dict:
    """`KEY=VALUE` strings (the value read as YAML) -> {key: value}. Raises AnalysisError."""
    changes = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise AnalysisError(f"--set {item!r}: expected KEY=VALUE", 2)
        try:
            changes[key.strip()] = yaml.safe_load(value)
        except yaml.YAMLError as e:
            raise AnalysisError(f"--set {item!r}: the value is not YAML ({' '.join(str(e).split())})", 2) from None
    if not changes:
        raise AnalysisError("nothing to change: give at least one --set KEY=VALUE", 2)
    return changes


def _check_source(src: Path, dest: Path, checkpoint: str, changes: dict) -> Path:
    """The checkpoint's folder, once source, destination and changes are known to be usable."""
    ckpt = src / "checkpoints" / checkpoint
    if not (src / "run.json").is_file():
        raise AnalysisError(f"{src}: not a run directory (no run.json)")
    if not (ckpt / "manifest.json").is_file():
        have = ", ".join(sorted(p.name for p in (src / "checkpoints").glob("ckpt_*"))) or "none"
        raise AnalysisError(f"{ckpt}: no such checkpoint (the run has: {have})")
    if dest.exists() and (not dest.is_dir() or any(dest.iterdir())):
        raise AnalysisError(f"{dest}: exists and is not an empty directory; choose another destination")
    bad = [k for k in changes if k in IDENTITY_KEYS]
    if bad:
        raise AnalysisError(f"--set {bad[0]}: the method and the seed are the run's identity and cannot change in a fork", 2)
    return ckpt


def _changed(stored: dict, changes: dict, source: str) -> tuple[dict, dict]:
    """(the resolved values of the changed keys, {key: [old, new]} for those that differ)."""
    from coher_kit.train.config import ConfigError, build_config

    try:
        base = build_config(stored, source).model_dump(mode="json")
        cfg = build_config({**stored, **changes}, "--set").model_dump(mode="json")
    except ConfigError as e:
        raise AnalysisError(" ".join(str(e).split()), 2) from None
    return {k: cfg[k] for k in changes}, {k: [base[k], cfg[k]] for k in changes if base[k] != cfg[k]}


def fork(src: Path, dest: Path, checkpoint: str, changes: dict) -> dict:
    """Make the fork (written beside `dest` and renamed into place); returns its `forked` event.
    Raises AnalysisError and then writes nothing."""
    from coher_kit._fs import write_atomic
    from coher_kit.train.rundir import RunDir, library_versions

    ckpt = _check_source(src, dest, checkpoint, changes)
    stored = yaml.safe_load((src / "config.yaml").read_text()) or {}
    values, changed = _changed(stored, changes, str(src / "config.yaml"))
    episodes = int(json.loads((ckpt / "manifest.json").read_text())["episodes"])

    tmp = dest.with_name(f".{dest.name}.tmp")
    if tmp.exists():
        shutil.rmtree(tmp)
    (tmp / "checkpoints").mkdir(parents=True)
    for name in SETUP_FILES + HISTORY_FILES:
        if (src / name).is_file():
            shutil.copy2(src / name, tmp / name)
    shutil.copytree(ckpt, tmp / "checkpoints" / checkpoint)
    write_atomic(tmp / "checkpoints" / "latest", checkpoint + "\n")
    write_atomic(tmp / "config.yaml", yaml.safe_dump({**stored, **values}, sort_keys=False))
    rd = RunDir(tmp, None)
    rd.truncate_after(episodes)
    event = {"event": "forked", "episodes": episodes, "from_run": str(src), "checkpoint": checkpoint,
             "changed": changed, "versions": library_versions()}
    rd.append_event(event)
    dest.parent.mkdir(parents=True, exist_ok=True)
    if dest.exists():
        dest.rmdir()
    tmp.rename(dest)
    return event
