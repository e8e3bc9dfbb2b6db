"""What a push run's training episodes did to the cube, window by window, read from its replay.

It reads the replay of a run's checkpoint (the latest unless one is named; checksums verified),
which holds every training episode up to the buffer's capacity in the order they were played, and
reports per window of `window` episodes, for the Fetch push observation (gripper position in 0:3,
cube position in 3:6):
* moved: share of episodes in which the cube got more than 2 cm from its start at some step;
* of the episodes that moved it, the share that ended it more than 2 cm closer to the goal
  (`toward_goal`, along the line from its start to the goal), more than 2 cm farther from it
  (`away_from_goal`), and more than 5 cm below its start height (`off_table`: fell off);
* behind: share of episodes in which the gripper was at some step more than 3 cm beyond the
  cube's centre on the side away from the goal (in the horizontal plane), where a push toward the
  goal starts;
* gripper_rise_m: median over episodes of the gripper's highest point above its start.
Episodes are training episodes (test rollouts are not in the replay). A window that runs past the
episodes held is cut at the last one.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from coher_kit.analysis import AnalysisError

MOVED_M = 0.02
TOWARD_M = 0.02
FELL_M = 0.05
BEHIND_M = 0.03


def episode_facts(obs: np.ndarray, goals: np.ndarray) -> dict[str, np.ndarray]:
    """Per episode: obs [n, T + 1, >= 6] (gripper 0:3, cube 3:6), goals [n, T, 3] -> boolean / float arrays [n]."""
    obs = np.asarray(obs, np.float64)
    grip, cube = obs[..., 0:3], obs[..., 3:6]
    start, goal = cube[:, 0], np.asarray(goals, np.float64)[:, 0]
    moved = (np.linalg.norm(cube - start[:, None], axis=-1) > MOVED_M).any(axis=1)
    to_goal = goal[:, :2] - start[:, :2]
    unit = to_goal / np.maximum(np.linalg.norm(to_goal, axis=-1, keepdims=True), 1e-9)
    progress = np.einsum("ij,ij->i", cube[:, -1, :2] - start[:, :2], unit)
    # the gripper beyond the cube's centre, seen from the goal: (grip - cube) . (-unit) > BEHIND_M
    behind = (np.einsum("itj,ij->it", grip[..., :2] - cube[..., :2], -unit) > BEHIND_M).any(axis=1)
    return {"moved": moved, "toward": progress > TOWARD_M, "away": progress < -TOWARD_M,
            "fell": cube[:, -1, 2] < start[:, 2] - FELL_M, "behind": behind,
            "rise": grip[..., 2].max(axis=1) - grip[:, 0, 2]}


def windows(facts: dict[str, np.ndarray], stage: np.ndarray, window: int) -> list[dict]:
    """The shares above per window of `window` consecutive episodes, with the stages played in it."""
    out = []
    n = facts["moved"].shape[0]
    for a in range(0, n, window):
        b = min(n, a + window)
        m = facts["moved"][a:b]
        share = (lambda k: round(float(facts[k][a:b][m].mean()), 3) if m.any() else None)
        out.append({"episodes": [a, b], "stages": sorted({int(s) for s in stage[a:b]}),
                    "moved": round(float(m.mean()), 3), "toward_goal": share("toward"),
                    "away_from_goal": share("away"), "off_table": share("fell"),
                    "behind": round(float(facts["behind"][a:b].mean()), 3),
                    "gripper_rise_m": round(float(np.median(facts["rise"][a:b])), 3)})
    return out


def _replay(run: Path, checkpoint: str | None) -> tuple[dict, int, Path]:
    """(replay arrays, episodes held, checkpoint path) of a push run's checkpoint."""
    from coher_kit.train.rundir import RunDir, RunDirError

    if not (run / "checkpoints").is_dir():
        raise AnalysisError(f"{run}: not a run directory with checkpoints")
    rd = RunDir(run, None)  # read only
    path = None if checkpoint is None else rd.ckpt_root / checkpoint
    if path is not None and not path.is_dir():
        raise AnalysisError(f"{run}: no checkpoint {checkpoint}")
    try:
        state, replay, path = rd.load_checkpoint(path)
    except (RunDirError, OSError, KeyError) as e:
        raise AnalysisError(" ".join(str(e).split())) from None
    added = int(state["scheduler"]["episodes"])
    held = min(added, replay["obs"].shape[0])
    if added > replay["obs"].shape[0]:  # the buffer wrapped: its oldest episodes are gone
        raise AnalysisError(f"{path}: the replay has wrapped ({added} episodes added, {held} held); "
                            "pick an earlier checkpoint")
    if replay["obs"].shape[-1] < 6 or replay["g"].shape[-1] != 3:
        raise AnalysisError(f"{path}: not a push task's replay (observation {replay['obs'].shape[-1]}, "
                            f"goal {replay['g'].shape[-1]} values)")
    return replay, held, path


def analyse(run: Path, window: int, checkpoint: str | None = None) -> dict:
    """The windows of one run's replay (the latest checkpoint unless `checkpoint` names one)."""
    replay, held, path = _replay(run, checkpoint)
    facts = episode_facts(replay["obs"][:held], replay["g"][:held])
    return {"run": run.name if run.name else str(run), "checkpoint": path.name, "episodes": held,
            "windows": windows(facts, replay["stage"][:held], window)}


def contacts(runs: list[Path], window: int, checkpoint: str | None = None) -> dict:
    """The document `analyze contacts --out` writes. Raises AnalysisError."""
    from coher_kit.train.rundir import library_versions

    if window < 1:
        raise AnalysisError(f"--window must be at least 1, got {window}", 2)
    results = [{"path": str(run), **analyse(run, window, checkpoint)} for run in runs]
    return {"benchmark": "push_contacts", "episode_counting": "training episodes; test rollouts not counted",
            "thresholds_m": {"moved": MOVED_M, "toward_or_away": TOWARD_M, "off_table": FELL_M, "behind": BEHIND_M},
            "runs": results, "versions": library_versions()}


def summary_lines(doc: dict) -> list[str]:
    """One line per run: per window, the share that moved the cube, toward the goal, from behind."""
    return [f"{r['path']} {r['checkpoint']}: " + "; ".join(
        f"{x['episodes'][0]}-{x['episodes'][1]} moved {x['moved']:.2f} toward {x['toward_goal']} "
        f"behind {x['behind']:.2f}" for x in r["windows"]) for r in doc["runs"]]
