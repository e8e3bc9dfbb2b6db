"""`coher-kit analyze contacts`: what the training episodes of a push run did to the cube."""

import json
from pathlib import Path

import numpy as np
import pytest

from coher_kit.analysis import AnalysisError
from coher_kit.analysis import contacts as push_contacts
from coher_kit.train.rundir import RunDir
from tests.analysis.cli import run as cli

T = 4
CUBE = np.array([1.3, 1.0, 0.425])
GOAL = np.array([1.3, 0.5, 0.425])  # the goal lies in -y of the cube, as on push.yaml's stage 1


def _episode(cube_path, grip_path):
    """obs [T + 1, 9]: gripper 0:3, cube 3:6, their difference 6:9."""
    cube, grip = np.asarray(cube_path, float), np.asarray(grip_path, float)
    return np.concatenate([grip, cube, cube - grip], axis=-1)


def _still(p, n=T + 1):
    return np.tile(p, (n, 1))


def _episodes():
    grip0 = np.array([1.36, 0.75, 0.42])
    behind = grip0 + [0, 0.35, 0.0]  # y 1.10: 10 cm past the cube, away from the goal
    steps = np.linspace(0, 1, T + 1)[:, None]
    return np.stack([
        _episode(_still(CUBE), _still(grip0)),                                     # nothing happens
        _episode(CUBE + steps * [0, -0.10, 0], _still(behind)),                   # pushed 10 cm toward the goal
        _episode(CUBE + steps * [0, 0.08, 0], grip0 + steps * [0, 0.2, 0.1]),     # pushed away, gripper rises 10 cm
        _episode(CUBE + steps * [0, 0.1, -0.3], _still(grip0)),                   # off the table
    ])


def test_each_episode_is_classified_by_what_happened_to_the_cube():
    obs = _episodes()
    f = push_contacts.episode_facts(obs, np.tile(GOAL, (4, T, 1)))
    assert f["moved"].tolist() == [False, True, True, True]
    assert f["toward"].tolist() == [False, True, False, False]
    assert f["away"].tolist() == [False, False, True, True]
    assert f["fell"].tolist() == [False, False, False, True]
    assert f["behind"].tolist() == [False, True, False, False]
    assert np.allclose(f["rise"], [0, 0, 0.1, 0])
    w = push_contacts.windows(f, np.zeros(4, int), window=3)
    assert [x["episodes"] for x in w] == [[0, 3], [3, 4]]
    assert w[0]["moved"] == round(2 / 3, 3) and w[0]["toward_goal"] == 0.5 and w[0]["away_from_goal"] == 0.5
    assert w[1]["off_table"] == 1.0 and w[1]["behind"] == 0.0


def _run_dir(root: Path, obs: np.ndarray, episodes: int, capacity: int) -> Path:
    n = obs.shape[0]
    replay = {"obs": np.zeros((capacity, T + 1, 9), np.float32), "g": np.zeros((capacity, T, 3), np.float32),
              "stage": np.full(capacity, -1, np.int32)}
    replay["obs"][:n], replay["g"][:n], replay["stage"][:n] = obs, GOAL, 0
    root.mkdir()
    RunDir(root, None).save_checkpoint(episodes, {"scheduler": {"episodes": episodes}}, replay, keep=2)
    return root


def test_the_command_reads_the_latest_checkpoint_and_refuses_what_it_cannot_read(tmp_path, capsys):
    run = _run_dir(tmp_path / "run", _episodes(), episodes=4, capacity=10)
    out = tmp_path / "out.json"
    code, stdout, err = cli(capsys, "analyze", "contacts", run, "--window", "2", "--out", out)
    assert code == 0, err
    doc = json.loads(out.read_text())
    (r,) = doc["runs"]
    assert r["checkpoint"] == "ckpt_000000004" and r["episodes"] == 4
    assert [x["moved"] for x in r["windows"]] == [0.5, 1.0]
    assert "numpy" in doc["versions"]
    assert stdout.splitlines()[0] == (f"{run} ckpt_000000004: 0-2 moved 0.50 toward 1.0 behind 0.50; "
                                      "2-4 moved 1.00 toward 0.0 behind 0.00")
    # a wrapped buffer (more episodes added than it holds) has lost its oldest: refused, file kept
    wrapped = _run_dir(tmp_path / "wrapped", _episodes(), episodes=40, capacity=10)
    code, stdout, err = cli(capsys, "analyze", "contacts", wrapped, "--out", out)
    assert (code, stdout) == (1, "") and "the replay has wrapped (40 episodes added, 10 held)" in err
    assert err.count("\n") == 1
    assert json.loads(out.read_text()) == doc
    code, _, err = cli(capsys, "analyze", "contacts", tmp_path, "--out", out)
    assert (code, err) == (1, f"error: coher-kit analyze contacts: {tmp_path}: not a run directory with checkpoints\n")
    code, _, err = cli(capsys, "analyze", "contacts", run, "--window", "0")
    assert code == 2 and err.startswith("error: coher-kit analyze contacts: Invalid value for '--window': ")


def test_a_replay_of_another_task_is_refused(tmp_path):
    # the toy task's: a 2-D point, no cube
    replay = {"obs": np.zeros((4, T + 1, 2), np.float32), "g": np.zeros((4, T, 2), np.float32),
              "stage": np.zeros(4, np.int32)}
    RunDir(tmp_path, None).save_checkpoint(4, {"scheduler": {"episodes": 4}}, replay, keep=2)
    with pytest.raises(AnalysisError, match="not a push task's replay"):
        push_contacts.analyse(tmp_path, 2)
