"""`coher-kit compile` on real files."""

from __future__ import annotations

from pathlib import Path

from typer.testing import CliRunner

from coher_kit.cli import app

REPO = Path(__file__).resolve().parents[2]


def test_compile_writes_each_stage_and_shared_assets(tmp_path):
    r = CliRunner().invoke(app, ["compile", str(REPO / "curricula" / "reach_wall.yaml"), "--out", str(tmp_path)])
    assert r.exit_code == 0, r.output
    scenes = sorted(tmp_path.glob("reach_wall/stage_*/scene.xml"))
    assert [p.parent.name for p in scenes] == ["stage_0", "stage_1"]
    assert (tmp_path / "assets" / "gripper_link.stl").is_file()
    assert "wrote" in r.output


def test_compile_one_stage(tmp_path):
    r = CliRunner().invoke(app, ["compile", str(REPO / "curricula" / "push.yaml"), "--out", str(tmp_path), "--stage", "2"])
    assert r.exit_code == 0, r.output
    assert [p.parent.name for p in tmp_path.glob("push/stage_*/scene.xml")] == ["stage_2"]


def test_compile_bad_stage_and_missing_file(tmp_path):
    r = CliRunner().invoke(app, ["compile", str(REPO / "curricula" / "push.yaml"), "--out", str(tmp_path), "--stage", "7"])
    # CliRunner turns an uncaught exception into exit code 1 without printing it: the command must
    # have exited itself (SystemExit), with one line naming the problem
    assert r.exit_code == 2 and isinstance(r.exception, SystemExit), r.exception  # a bad option value
    assert "Invalid value for '--stage': no stage '7' in curriculum 'push'" in r.output
    assert len(r.output.strip().splitlines()) == 1
    r = CliRunner().invoke(app, ["compile", str(tmp_path / "none.yaml"), "--out", str(tmp_path)])
    assert r.exit_code == 1 and isinstance(r.exception, SystemExit), r.exception
    assert r.output == f"error: coher-kit compile: {tmp_path / 'none.yaml'}:1: <file>: no such file\n"
