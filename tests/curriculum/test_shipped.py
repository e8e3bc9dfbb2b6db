"""The shipped curricula are valid and carry the paper's numbers (shared paper-facts)."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import pytest
import yaml
from typer.testing import CliRunner

from coher_kit.cli import app
from coher_kit.curriculum.loader import load_curriculum
from coher_kit.curriculum.schema import SCHEMA_FILE, schema_is_current, schema_text

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = sorted((ROOT / "curricula").glob("*.yaml"))


def test_validate_command_accepts_the_paper_curricula():
    result = CliRunner().invoke(app, ["validate", str(ROOT / "curricula/push.yaml"), str(ROOT / "curricula/pick_and_place.yaml")])
    assert result.exit_code == 0, result.output


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_shipped_file_is_valid_and_points_at_the_schema(path):
    load_curriculum(path)
    first = path.read_text().splitlines()[0]
    assert first == "# yaml-language-server: $schema=../schemas/curriculum.schema.json"
    # what an editor does with that line: the raw YAML validates against the JSON Schema
    jsonschema.validate(yaml.safe_load(path.read_text()), json.loads((ROOT / SCHEMA_FILE).read_text()))


def _stage_geometry(cur):
    return [[(o.name, o.center_m, o.size_m) for o in s.obstacles] for s in cur.resolved_stages()]


def test_push_matches_paper_fig2():
    cur = load_curriculum(ROOT / "curricula/push.yaml")
    a = ("obstacle0", (0.15, 0.10, 0.05), (0.2, 0.02, 0.1))
    b = ("obstacle1", (-0.15, 0.10, 0.05), (0.2, 0.02, 0.1))
    c = ("obstacle2", (0.0, -0.10, 0.05), (0.2, 0.02, 0.1))
    assert _stage_geometry(cur) == [[], [a], [a, b], [a, b, c]]
    assert [s.delta for s in cur.stages] == [0.9] * 4
    assert cur.object.region.x_m == (-0.15, 0.15) and cur.object.region.y_m == (0.15, 0.35)
    assert cur.goal.region.x_m == (-0.2, 0.2) and cur.goal.region.y_m == (-0.35, -0.15)
    assert cur.episode_steps == 100 and cur.distance_threshold_m == 0.05
    # the paper's 10 cm gap between stage 3's two walls
    x_right_of_b = b[1][0] + b[2][0] / 2
    x_left_of_a = a[1][0] - a[2][0] / 2
    assert x_left_of_a - x_right_of_b == pytest.approx(0.10)


def test_pick_and_place_matches_paper_fig1():
    cur = load_curriculum(ROOT / "curricula/pick_and_place.yaml")
    a = ("obstacle0", (0.15, 0.05, 0.25), (0.2, 0.02, 0.5))
    b = ("obstacle1", (-0.10, 0.05, 0.15), (0.3, 0.02, 0.3))
    c = ("obstacle2", (0.15, -0.10, 0.45), (0.2, 0.02, 0.9))
    assert _stage_geometry(cur) == [[], [a], [a, b], [a, b, c]]
    assert [s.delta for s in cur.stages] == [0.7] * 4
    assert cur.goal.air_probability == 0.5 and cur.goal.air_height_m == (0.0, 0.45)


def test_schema_file_is_current():
    assert schema_is_current(ROOT / SCHEMA_FILE), "run `coher-kit schema` to refresh schemas/"


def test_schema_check_detects_staleness(tmp_path):
    stale = tmp_path / "s.json"
    stale.write_text(schema_text().replace("FULL extents", "half extents"))
    runner = CliRunner()
    result = runner.invoke(app, ["schema", "--check", "--out", str(stale)])
    assert result.exit_code == 1 and "refresh it with `coher-kit schema`" in result.output
    assert runner.invoke(app, ["schema", "--out", str(stale)]).exit_code == 0
    assert runner.invoke(app, ["schema", "--check", "--out", str(stale)]).exit_code == 0


def test_schema_out_that_cannot_be_written_is_one_line(tmp_path):
    runner = CliRunner()
    r = runner.invoke(app, ["schema", "--out", str(tmp_path)])
    assert r.exit_code == 1 and isinstance(r.exception, SystemExit)
    assert r.output == f"error: coher-kit schema: {tmp_path}: is a directory; give the schema file's name\n"
    (tmp_path / "file").write_text("mine")
    r = runner.invoke(app, ["schema", "--out", str(tmp_path / "file" / "s.json")])
    assert r.exit_code == 1 and isinstance(r.exception, SystemExit)
    assert r.output.startswith(f"error: coher-kit schema: {tmp_path / 'file' / 's.json'}: cannot write the schema: ")
    assert r.output.count("\n") == 1
    assert (tmp_path / "file").read_text() == "mine"


def test_schema_check_finds_the_checkout_schema_from_any_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # no schemas/ here
    r = CliRunner().invoke(app, ["schema", "--check"])
    assert r.exit_code == 0, r.output
    assert r.stdout.strip() == f"{ROOT / SCHEMA_FILE}: up to date"
    assert not (tmp_path / "schemas").exists()
