"""Small file helpers of the Franka export: atomic writes, file hashes, stage selection."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from coher_kit._fs import write_atomic  # noqa: F401 - re-exported for the franka modules
from coher_kit.curriculum.models import Curriculum, ResolvedStage

ERR_STAGE_RANGE = "--stage {spec}: curriculum '{name}' has stages 0..{last} (or give a stage name: {names})"


class StageError(ValueError):
    """A stage that cannot be exported (the message names it)."""


class StageChoiceError(StageError):
    """A --stage value that names no stage of the curriculum (a bad option value: exit code 2)."""


def sha256_of(path: str | os.PathLike) -> str:
    """Hex SHA-256 of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def select_stage(cur: Curriculum, spec: str | int | None) -> ResolvedStage:
    """The stage named by its 0-based index (as `compile --stage` and `preview --stage` count) or name.

    None selects the last stage (the one the paper builds in the real world). The paper's "stage 4"
    of pick-and-place is index 3, 'tall_wall'.
    """
    stages = cur.resolved_stages()
    if spec is None:
        return stages[-1]
    text = str(spec).strip()
    for st in stages:
        if st.name == text:
            return st
    try:
        i = int(text)
    except ValueError:
        i = -1
    if 0 <= i < len(stages):
        return stages[i]
    names = ", ".join(st.name for st in stages)
    raise StageChoiceError(ERR_STAGE_RANGE.format(spec=text, name=cur.name, last=len(stages) - 1, names=names))
