"""Fork a training run at one of its checkpoints, with some settings changed: an A/B test of one stage.

Run: python benchmarks/fork_run.py SRC_RUN DEST_RUN --checkpoint ckpt_000010350 --set current_stage_share=0.5
then continue the fork with `coher-kit train CURRICULUM --run-dir DEST_RUN --resume`.

The fork gets the source's setup files, its metrics and events up to the checkpoint, and that one
checkpoint as its `latest`; its config.yaml is the source's with the `--set` values, and its
events.jsonl records a `forked` event (source, checkpoint, changed keys, library versions). The
source is only read. A resumed run gives the numbers of the run that never stopped (checkpoints
carry the envs' reset streams since session 10), so the source's own continuation past the
checkpoint is the control: the two differ only in the changed settings, from that episode on. For a
source whose checkpoints are older, resume the control from the same checkpoint too (its envs are
reseeded there).
The method and the seed cannot change (they are the run's identity).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

SETUP_FILES = ("run.json", "config.yaml", "curriculum.yaml", "curriculum.resolved.json", "stages.json", "versions.json")
IDENTITY_KEYS = ("method", "seed")


def fork(src: Path, dest: Path, checkpoint: str, changes: dict) -> dict:
    """Make the fork; returns the `forked` event. Raises SystemExit with a one-line message."""
    from coher_kit._fs import write_atomic
    from coher_kit.train.config import ConfigError, build_config
    from coher_kit.train.rundir import RunDir, library_versions

    ckpt = src / "checkpoints" / checkpoint
    if not (src / "run.json").is_file():
        raise SystemExit(f"{src}: not a run directory (no run.json)")
    if not (ckpt / "manifest.json").is_file():
        have = ", ".join(sorted(p.name for p in (src / "checkpoints").glob("ckpt_*"))) or "none"
        raise SystemExit(f"{ckpt}: no such checkpoint (the run has: {have})")
    if dest.exists() and any(dest.iterdir()):
        raise SystemExit(f"{dest}: exists and is not empty; choose another destination")
    bad = [k for k in changes if k in IDENTITY_KEYS]
    if bad:
        raise SystemExit(f"--set {bad[0]}: the method and the seed are the run's identity and cannot change in a fork")
    stored = yaml.safe_load((src / "config.yaml").read_text()) or {}
    try:
        base = build_config(stored, str(src / "config.yaml")).model_dump(mode="json")
        cfg = build_config({**stored, **changes}, "--set").model_dump(mode="json")
    except ConfigError as e:
        raise SystemExit(str(e)) from None
    episodes = int(json.loads((ckpt / "manifest.json").read_text())["episodes"])
    changed = {k: [base[k], cfg[k]] for k in changes if base[k] != cfg[k]}

    tmp = dest.with_name(f".{dest.name}.tmp")
    if tmp.exists():
        shutil.rmtree(tmp)
    (tmp / "checkpoints").mkdir(parents=True)
    for name in SETUP_FILES:
        if (src / name).is_file():
            shutil.copy2(src / name, tmp / name)
    for name in ("metrics.csv", "events.jsonl"):
        if (src / name).is_file():
            shutil.copy2(src / name, tmp / name)
    shutil.copytree(ckpt, tmp / "checkpoints" / checkpoint)
    write_atomic(tmp / "checkpoints" / "latest", checkpoint + "\n")
    write_atomic(tmp / "config.yaml", yaml.safe_dump({**stored, **{k: cfg[k] for k in changes}}, sort_keys=False))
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("src", type=Path, help="the run directory to fork (only read)")
    ap.add_argument("dest", type=Path, help="the new run directory (absent or empty)")
    ap.add_argument("--checkpoint", required=True, help="checkpoint to start from, e.g. ckpt_000010350")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a changed setting (the value is read as YAML); repeat for several")
    args = ap.parse_args()
    changes = {}
    for item in args.set:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise SystemExit(f"--set {item!r}: expected KEY=VALUE")
        changes[key.strip()] = yaml.safe_load(value)
    if not changes:
        raise SystemExit("nothing to change: give at least one --set KEY=VALUE")
    ev = fork(args.src, args.dest, args.checkpoint, changes)
    print(f"fork_run: {args.dest} starts at episode {ev['episodes']} of {args.src} with "
          + ", ".join(f"{k} {a!r} -> {b!r}" for k, (a, b) in ev["changed"].items()))


if __name__ == "__main__":
    main()
