"""Checkpoint files of a run directory: a save never leaves `latest` without a checkpoint to load."""

from __future__ import annotations

import os
import shutil

import numpy as np
import pytest

from coher_kit.train.rundir import RunDir, RunDirError, RunIdentity


@pytest.fixture
def rd(tmp_path):
    return RunDir.open(tmp_path / "run", RunIdentity("toy-point", "0" * 64, "coher", 0), resume=False)


def save(rd, episodes, tag):
    return rd.save_checkpoint(episodes, {"tag": tag}, {"obs": np.full(3, episodes, np.float32)}, keep=3)


def test_a_second_save_at_the_same_count_replaces_the_first_and_leaves_nothing_aside(rd):
    save(rd, 0, "start")
    save(rd, 4, "first")
    save(rd, 4, "again")  # the end of a run right after a shift's checkpoint
    state, _, path = rd.load_checkpoint()
    assert state == {"tag": "again"} and path.name == "ckpt_000000004"
    assert sorted(p.name for p in rd.ckpt_root.iterdir()) == ["ckpt_000000000", "ckpt_000000004", "latest"]


def test_a_save_stopped_between_its_two_renames_still_resumes(rd):
    save(rd, 0, "start")
    final = save(rd, 4, "first")
    # what a kill right after the old copy was moved aside leaves: latest names a missing directory
    os.replace(final, rd.ckpt_root / ".ckpt_000000004.old")
    state, replay, path = rd.load_checkpoint()
    assert state == {"tag": "first"} and replay["obs"][0] == 4
    save(rd, 4, "again")  # the next save clears the copy aside
    assert rd.load_checkpoint()[0] == {"tag": "again"}
    assert not (rd.ckpt_root / ".ckpt_000000004.old").exists()


def test_deleting_a_corrupt_checkpoint_as_advised_resumes_from_the_one_before(rd):
    save(rd, 0, "start")
    final = save(rd, 4, "first")
    (final / "state.pt").write_bytes(b"torn")
    with pytest.raises(RunDirError, match="corrupt checkpoint .*; delete it to resume from ckpt_000000000"):
        rd.load_checkpoint()
    shutil.rmtree(final)
    state, _, path = rd.load_checkpoint()
    assert state == {"tag": "start"} and path.name == "ckpt_000000000"
    shutil.rmtree(path)
    with pytest.raises(RunDirError, match="no checkpoint to resume from"):
        rd.load_checkpoint()


def test_a_torn_last_line_of_the_appended_files_is_dropped(rd):
    # what a kill in the middle of an append leaves: the last line without its newline
    rd.append_event({"event": "shift", "episodes": 50})
    rd.append_metrics({"episodes": 50, "stage": 0, "success": 0.5})
    with open(rd.root / "events.jsonl", "a") as f:
        f.write('{"event": "shift", "epis')
    with open(rd.root / "metrics.csv", "a") as f:
        f.write("100,5000,1")
    assert rd.read_events() == [{"event": "shift", "episodes": 50}]
    assert [r["episodes"] for r in rd.read_metrics()] == ["50"]
    (rd.root / "events.jsonl").write_text('{"event": "shift", "epis\n')  # a whole line that is not JSON
    with pytest.raises(RunDirError, match="events.jsonl:1: not a JSON line"):
        rd.read_events()
