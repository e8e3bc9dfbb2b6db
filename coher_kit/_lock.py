"""One writer per directory: an exclusive lock on a run directory or a sweep directory for as long
as a process writes it.

The lock is `fcntl.flock` on DIR/.lock, which names its holder (pid, host, since when). The kernel
drops a flock when its process dies, however it dies, so a lock file whose flock is free is stale:
the next writer takes it over and says whose it was. A second writer while the holder lives is
refused with one line naming the holder's pid and host.
"""

from __future__ import annotations

import datetime
import fcntl
import json
import os
import socket
from pathlib import Path

LOCK_NAME = ".lock"
ERR_HELD = "{dir}: in use by {holder}, which writes this {what}; wait for it to finish or stop it"
NOTE_STALE = "{dir}: took over the lock of {holder}, which is no longer running"


class LockHeld(RuntimeError):
    """Another live process holds the directory's lock (the message names its pid and host)."""


def _describe(text: str) -> str | None:
    try:
        d = json.loads(text)
        return f"pid {int(d['pid'])} on {d['host']} (since {d['since']})"
    except (ValueError, KeyError, TypeError):
        return None


class DirLock:
    """The lock of one directory; `acquire()` creates the directory if needed, `release()` frees it."""

    def __init__(self, directory: str | os.PathLike, what: str = "directory"):
        self.directory = Path(directory)
        self.path = self.directory / LOCK_NAME
        self.what = what
        self._fd: int | None = None

    @property
    def held(self) -> bool:
        return self._fd is not None

    def check(self) -> None:
        """Raise LockHeld if a live process holds the lock now; creates and changes nothing (a
        cheap early test: only acquire() makes the directory this process's)."""
        if self._fd is not None:
            return
        try:
            fd = os.open(self.path, os.O_RDONLY)
        except FileNotFoundError:
            return
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            raise self._held(fd) from None
        finally:
            os.close(fd)  # closing frees the shared lock taken above

    def acquire(self) -> str | None:
        """Take the lock (LockHeld if a live process has it). Returns a one-line note when a stale
        lock of a process that is gone was taken over, else None."""
        if self._fd is not None:
            return None
        self.directory.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            error = self._held(fd)
            os.close(fd)
            raise error from None
        previous = _describe(os.pread(fd, 4096, 0).decode("utf-8", "replace"))
        me = {"pid": os.getpid(), "host": socket.gethostname(),
              "since": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")}
        os.ftruncate(fd, 0)
        os.pwrite(fd, (json.dumps(me) + "\n").encode(), 0)
        self._fd = fd
        return NOTE_STALE.format(dir=self.directory, holder=previous) if previous else None

    def _held(self, fd: int) -> LockHeld:
        """The error for a lock a live process holds, naming the holder its lock file records."""
        holder = _describe(os.pread(fd, 4096, 0).decode("utf-8", "replace")) or "another process"
        return LockHeld(ERR_HELD.format(dir=self.directory, holder=holder, what=self.what))

    def release(self) -> None:
        """Free the lock; the emptied lock file tells the next writer that nobody crashed."""
        if self._fd is None:
            return
        try:
            os.ftruncate(self._fd, 0)
        except OSError:
            pass  # a directory removed under us (a sweep restarting a run): nothing to tidy
        fcntl.flock(self._fd, fcntl.LOCK_UN)
        os.close(self._fd)
        self._fd = None

    def __enter__(self) -> DirLock:
        self.acquire()
        return self

    def __exit__(self, *exc) -> None:
        self.release()
