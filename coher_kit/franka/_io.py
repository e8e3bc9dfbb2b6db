"""Small file helpers of the Franka export: atomic writes, file hashes, stage selection."""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

from coher_kit.curriculum.models import Curriculum, ResolvedStage

ERR_STAGE_RANGE = "--stage {spec}: curriculum '{name}' has stages 1..{n} (or give a stage name: {names})"


class StageError(ValueError):
    """A --stage value that names no stage of the curriculum."""


def write_atomic(path: str | os.PathLike, data: bytes | str) -> Path:
    """Write data to path through a temporary file in the same folder and os.replace; returns path.

    A reader never sees a half-written file, and an interrupted export leaves the old file intact.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if isinstance(data, str):
        data = data.encode("utf-8")
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def sha256_of(path: str | os.PathLike) -> str:
    """Hex SHA-256 of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def select_stage(cur: Curriculum, spec: str | int | None) -> ResolvedStage:
    """The stage named by a 1-based number (as the paper counts: stage 1..N) or by its name.

    None selects the last stage (the one the paper builds in the real world).
    """
    stages = cur.resolved_stages()
    if spec is None:
        return stages[-1]
    text = str(spec).strip()
    for st in stages:
        if st.name == text:
            return st
    try:
        n = int(text)
    except ValueError:
        n = 0
    if 1 <= n <= len(stages):
        return stages[n - 1]
    names = ", ".join(st.name for st in stages)
    raise StageError(ERR_STAGE_RANGE.format(spec=text, name=cur.name, n=len(stages), names=names))
