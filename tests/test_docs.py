"""The README and docs/ as the project promises them: a short README whose results table is the
one made from the committed results files, every training option documented, every experiment
file with its header, and links that resolve."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
SCRIPT = REPO / "scripts" / "results_table.py"
EXPERIMENT_FIELDS = ("Question", "Declaration", "Seeds", "Command", "Result", "Commit and date")


def table_check(path: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), "--check", str(path)], capture_output=True, text=True,
                          cwd=REPO, timeout=60)


def test_the_readme_is_short_and_keeps_the_two_commands():
    text = README.read_text()
    assert len(text.splitlines()) <= 200
    assert "bash scripts/setup.sh && .venv/bin/coher-kit train curricula/reach_wall.yaml\n" in text
    assert "MUJOCO_GL=egl .venv/bin/python -m pytest -q\n" in text


def test_the_readme_results_table_is_the_one_the_script_makes(tmp_path):
    done = table_check(README)
    assert done.returncode == 0, done.stderr
    printed = subprocess.run([sys.executable, str(SCRIPT)], capture_output=True, text=True, cwd=REPO, timeout=60)
    assert printed.stdout.strip() in README.read_text()
    assert "| push | `fast` | coher (a, b) | 10-19 | 10 of 10 | 8,900 | 20,450 (40 seeds) |" in printed.stdout
    # a number typed over by hand is caught
    edited = tmp_path / "README.md"
    edited.write_text(README.read_text().replace("| 8,900 |", "| 8,800 |"))
    done = table_check(edited)
    assert done.returncode == 1 and "differs from the results files" in done.stderr


def test_every_training_option_is_documented():
    from coher_kit.train.config import TrainConfig

    text = (REPO / "docs" / "training.md").read_text()
    missing = [name for name in TrainConfig.model_fields if f"`{name}`" not in text]
    assert missing == []


@pytest.mark.parametrize("path", sorted((REPO / "docs" / "experiments").glob("*.md")), ids=lambda p: p.name)
def test_every_recorded_experiment_has_its_header(path):
    text = path.read_text()
    if "## Record" not in text:  # the index, or an experiment declared before its runs
        return
    for field in EXPERIMENT_FIELDS:
        assert re.search(rf"^\* \*\*{field}:\*\* \S", text, re.M), f"{path.name}: no {field}"


def test_relative_links_of_the_readme_and_docs_resolve():
    broken = []
    for md in [README, *sorted((REPO / "docs").rglob("*.md"))]:
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", md.read_text()):
            if "://" not in target and not (md.parent / target).exists():
                broken.append(f"{md.relative_to(REPO)}: {target}")
    assert broken == []
