"""One writer per run or sweep directory: a second process is refused naming the holder; the lock
of a process that died is taken over."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from coher_kit._lock import DirLock, LockHeld
from coher_kit.cli import app

REPO = Path(__file__).resolve().parents[1]
REACH = REPO / "curricula" / "reach_wall.yaml"
TINY = REPO / "tests" / "train" / "fixtures" / "tiny.yaml"
PICK_AND_PLACE = REPO / "curricula" / "pick_and_place.yaml"
HOLD = ("import sys, time\nfrom coher_kit._lock import DirLock\nDirLock(sys.argv[1]).acquire()\n"
        "print('held', flush=True)\ntime.sleep(600)\n")


@pytest.fixture
def holder():
    """Start a second process that holds a directory's lock until killed."""
    procs = []

    def start(directory: Path) -> subprocess.Popen:
        p = subprocess.Popen([sys.executable, "-c", HOLD, str(directory)], stdout=subprocess.PIPE, text=True,
                             cwd=REPO, env={**os.environ, "PYTHONPATH": str(REPO)})
        procs.append(p)
        assert p.stdout.readline() == "held\n"
        return p

    yield start
    for p in procs:
        if p.poll() is None:
            p.kill()
        p.wait()


def test_a_second_writer_is_refused_and_a_dead_holders_lock_is_taken_over(tmp_path, holder):
    p = holder(tmp_path / "run")
    with pytest.raises(LockHeld, match=rf"{tmp_path / 'run'}: in use by pid {p.pid} on {socket.gethostname()} \(since "):
        DirLock(tmp_path / "run").acquire()
    p.send_signal(signal.SIGKILL)  # dies without cleaning up: its lock file still names it
    p.wait()
    lock = DirLock(tmp_path / "run")
    note = lock.acquire()
    assert note.startswith(f"{tmp_path / 'run'}: took over the lock of pid {p.pid} on {socket.gethostname()}")
    lock.release()
    again = DirLock(tmp_path / "run")
    assert again.acquire() is None  # released cleanly: nothing to take over
    again.release()


def test_train_refuses_a_run_directory_another_process_writes(tmp_path, holder):
    run = tmp_path / "run"
    p = holder(run)
    r = CliRunner().invoke(app, ["train", str(REACH), "--config", str(TINY), "--run-dir", str(run), "--no-progress",
                                 "--max-episodes", "2"])
    assert r.exit_code == 1, r.output
    assert r.stderr.startswith(f"error: coher-kit train: {run}: in use by pid {p.pid} on ") and r.stderr.count("\n") == 1
    assert sorted(x.name for x in run.iterdir()) == [".lock"]  # nothing written
    p.kill()
    p.wait()
    r = CliRunner().invoke(app, ["train", str(REACH), "--config", str(TINY), "--run-dir", str(run), "--no-progress",
                                 "--max-episodes", "2"])
    assert r.exit_code == 0, r.output
    assert f"took over the lock of pid {p.pid}" in r.stderr
    assert (run / "summary.json").is_file()


def test_train_refuses_a_held_run_directory_before_recording_demonstrations(tmp_path, holder, monkeypatch):
    """The run directory's checks come first: a lock held by another process is reported at once,
    not after the scripted episodes that the demonstrations take (a minute on the Panda)."""
    import coher_kit.train.demos as demos

    def recorded(*args, **kwargs):
        raise AssertionError("demonstrations recorded before the run directory was checked")

    monkeypatch.setattr(demos, "record_demonstrations", recorded)
    run = tmp_path / "run"
    p = holder(run)
    r = CliRunner().invoke(app, ["train", str(PICK_AND_PLACE), "--set", "demo_episodes=2", "--run-dir", str(run),
                                 "--no-progress", "--max-episodes", "2"])
    assert r.exit_code == 1, r.output
    assert r.stderr.startswith(f"error: coher-kit train: {run}: in use by pid {p.pid} on ") and r.stderr.count("\n") == 1
    assert sorted(x.name for x in run.iterdir()) == [".lock"]  # nothing written, the holder's lock file kept
    with pytest.raises(LockHeld):  # the check took nothing from the holder
        DirLock(run).check()


def test_check_reports_a_live_holder_and_creates_nothing(tmp_path, holder):
    DirLock(tmp_path / "none").check()
    assert not (tmp_path / "none").exists()
    p = holder(tmp_path / "run")
    with pytest.raises(LockHeld, match=rf"in use by pid {p.pid} on "):
        DirLock(tmp_path / "run").check()
    p.kill()
    p.wait()
    DirLock(tmp_path / "run").check()  # a dead holder's lock is free: no error
    lock = DirLock(tmp_path / "run")
    assert lock.acquire().startswith(f"{tmp_path / 'run'}: took over the lock of pid {p.pid}")  # check left it as it was
    lock.release()


def test_sweep_refuses_a_sweep_directory_another_sweep_writes(tmp_path, holder):
    out = tmp_path / "sweep"
    p = holder(out)
    t0 = time.monotonic()
    r = CliRunner().invoke(app, ["sweep", str(REACH), "--out", str(out), "--seeds", "0", "--methods", "coher"])
    assert r.exit_code == 1, r.output
    assert r.stderr == f"error: coher-kit sweep: {out}: in use by " + r.stderr.split(" in use by ", 1)[1]
    assert f"pid {p.pid}" in r.stderr and "sweep directory" in r.stderr and r.stdout == ""
    assert sorted(x.name for x in out.iterdir()) == [".lock"] and time.monotonic() - t0 < 60
