"""The repository tells its history by date and commit: no tracked file names or contains a
development-round label (a numbered session, or a results file suffixed with one)."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
# a numbered session or sessions, with a space or a hyphen; a run's own resumes are not numbered
TEXT_LABEL = re.compile(r"\bsessions?[ -]\d+", re.IGNORECASE)
# results files named after a round: an _s, its number and maybe a b before .json
NAME_LABEL = re.compile(r"_s\d+b?\.json\b")
UNTRACKED_DIRS = {".git", ".venv", "runs", "report", "__pycache__", ".pytest_cache", "node_modules"}


def tracked_files() -> list[Path]:
    """The files git tracks (all of the repository's files in a checkout without git)."""
    try:
        out = subprocess.run(["git", "ls-files", "-z"], cwd=REPO, capture_output=True, check=True).stdout
        return [REPO / p for p in out.decode().split("\0") if p]
    except (OSError, subprocess.CalledProcessError):
        return [p for p in REPO.rglob("*") if p.is_file()
                and not UNTRACKED_DIRS & set(p.relative_to(REPO).parts)]


def labels_in(text: str) -> list[str]:
    return [m.group(0) for m in TEXT_LABEL.finditer(text)] + [m.group(0) for m in NAME_LABEL.finditer(text)]


def test_the_patterns_find_the_labels_they_are_for():
    s = "ession"  # split so that this file does not hold the labels it looks for
    found = labels_in(f"seeds 2-3 (s{s}s 23-24); S{s} 8: ...; the s{s}-36 host; see x_s" "36b.json, y_s" "21.json")
    assert found == [f"s{s}s 23", f"S{s} 8", f"s{s}-36", "_s" "36b.json", "_s" "21.json"]
    assert labels_in("a resumed session of a run; seed_3.json; 36 sessions; runs/r60_seed4.json") == []


def test_no_tracked_file_carries_a_round_label():
    found = []
    for path in tracked_files():
        rel = path.relative_to(REPO).as_posix()
        found += [f"{rel}: file name" for _ in NAME_LABEL.finditer(rel)]
        if not path.is_file():
            continue
        try:
            text = path.read_text(encoding="utf-8")
        except (UnicodeDecodeError, OSError):
            continue  # images and other binary files
        for i, line in enumerate(text.splitlines(), 1):
            found += [f"{rel}:{i}: {label}" for label in labels_in(line)]
    assert found == [], f"{len(found)} development-round labels; tell the history by date and commit: " + "; ".join(found[:20])
