"""`coher-kit preview` on real files: exports, bad input as one line, the command is registered."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from tests.preview.test_static import scene_nodes

REPO = Path(__file__).resolve().parents[2]
REACH = str(REPO / "curricula" / "reach_wall.yaml")


@pytest.fixture(scope="module")
def app():
    from coher_kit import cli

    return cli.app


def run(app, *args):
    return CliRunner().invoke(app, ["preview", *args])


def one_error_line(r, code: int = 1) -> str:
    """The error without its `error: coher-kit preview: ` prefix."""
    assert r.exit_code == code and isinstance(r.exception, SystemExit), (r.output, r.exception)
    assert "Traceback" not in r.output
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1, r.output
    assert lines[0].startswith("error: coher-kit preview: "), lines[0]
    return lines[0].removeprefix("error: coher-kit preview: ")


def test_png_and_html_exports(app, tmp_path):
    r = run(app, REACH, "--png", str(tmp_path / "png"), "--html", str(tmp_path / "reach.html"))
    assert r.exit_code == 0, r.output
    assert sorted(p.name for p in (tmp_path / "png").iterdir()) == ["reach_wall_stage_0.png", "reach_wall_stage_1.png"]
    nodes = scene_nodes((tmp_path / "reach.html").read_text())
    assert {"/stage_0/geom/robot0_gripper_link", "/stage_1/geom/wall"} <= nodes and "/stage_0/geom/wall" not in nodes
    assert f"wrote {tmp_path / 'reach.html'}" in r.output


def test_missing_file(app, tmp_path):
    line = one_error_line(run(app, str(tmp_path / "none.yaml"), "--png", str(tmp_path)))
    assert "none.yaml" in line


def test_invalid_curriculum_names_file_and_line(app, tmp_path):
    bad = tmp_path / "bad.yaml"
    text = Path(REACH).read_text()
    bad.write_text(text.replace("delta: 0.8", "delta: 1.8"))
    lineno = text[: text.index("delta: 0.8")].count("\n") + 1
    line = one_error_line(run(app, str(bad)))
    assert line.startswith(f"{bad}:{lineno}: stages[1].delta:"), line


def test_stage_out_of_range_before_anything_is_written(app, tmp_path):
    line = one_error_line(run(app, REACH, "--stage", "4", "--png", str(tmp_path / "png")), 2)
    assert "Invalid value for '--stage': no stage '4' in curriculum 'reach_wall' (stages: 0 open, 1 wall)" in line
    assert not (tmp_path / "png").exists()
    line = one_error_line(run(app, REACH, "--stage", "4"), 2)  # the server is never started
    assert "no stage '4'" in line


def test_unusable_host_or_port_is_one_line_not_a_hang(app):
    line = one_error_line(run(app, REACH, "--host", "192.0.2.254"))  # TEST-NET: not this machine
    assert line.startswith("--host 192.0.2.254: cannot listen there"), line
    line = one_error_line(run(app, REACH, "--port", "70000"), 2)
    assert line.startswith("Invalid value for '--port': "), line


def test_policy_of_a_missing_run_is_one_line(app, tmp_path):
    line = one_error_line(run(app, REACH, "--run", str(tmp_path / "run")))
    assert line.startswith(f"--run {tmp_path / 'run'}: ") and "policy_final.pt" in line


def test_static_outputs_refuse_a_directory_page_and_a_policy(app, tmp_path):
    line = one_error_line(run(app, REACH, "--html", str(tmp_path)), 2)
    assert line.startswith(f"Invalid value for '--html': {tmp_path} is a directory; give the page's file name"), line
    line = one_error_line(run(app, REACH, "--html", str(tmp_path / "p.html"), "--run", str(tmp_path / "run")), 2)
    assert line.startswith("Invalid value for '--run': rollouts play in the live viewer only"), line
    assert list(tmp_path.iterdir()) == []  # nothing written, no temporary file left


def test_registered_in_the_coher_kit_cli():
    from coher_kit import cli

    assert "coher_kit.preview.commands" in cli._COMMAND_MODULES
    r = CliRunner().invoke(cli.app, ["preview", "--help"])
    assert r.exit_code == 0 and "--html" in r.output and "--run RUN" in r.output
