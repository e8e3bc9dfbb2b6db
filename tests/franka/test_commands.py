"""`coher-kit export-franka` / `import-franka` on the command line: outputs, messages, exit codes."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from coher_kit.cli import app

from tests.franka.conftest import PICK_AND_PLACE

runner = CliRunner()


def test_export_then_import(tmp_path):
    out = tmp_path / "real"
    res = runner.invoke(app, ["export-franka", str(PICK_AND_PLACE), "--stage", "3", "--out", str(out),
                              "--mount", "x=-0.42,yaw=5"])  # fmt: skip
    assert res.exit_code == 0, res.output
    assert "stage 3 'tall_wall'" in res.stdout
    assert "warning: coher-kit export-franka: obstacle2 (obstacle)" in res.stderr
    for f in ("layout.json", "layout.csv", "sheet.svg", "sheet.pdf", "meshes/scene.glb", "meshes/scene.stl",
              "moveit/collision_objects.yaml", "moveit/pick_and_place_tall_wall.scene"):  # fmt: skip
        assert (out / f).is_file(), f
        assert str(out / f) in res.stdout
    doc = json.loads((out / "layout.json").read_text())
    assert doc["mounting"]["x_m"] == -0.42 and doc["mounting"]["yaw_deg"] == 5.0
    res = runner.invoke(app, ["import-franka", str(out / "layout.json"), "--out", str(tmp_path / "back.yaml")])
    assert res.exit_code == 0, res.output
    assert res.stdout.strip() == f"wrote {tmp_path / 'back.yaml'}"
    res = runner.invoke(app, ["validate", str(tmp_path / "back.yaml")])
    assert res.exit_code == 0, res.output


def test_bad_inputs_one_line_exit_1(tmp_path):
    clash = tmp_path / "clash.yaml"  # an obstacle named like the layout's table item (meshes/table.stl)
    clash.write_text((PICK_AND_PLACE.parent / "reach_wall.yaml").read_text().replace("name: wall,", "name: table,"))
    cases = [
        (["export-franka", str(clash), "--out", str(tmp_path)],
         "stage 1 'wall': obstacle name 'table' is also a name of the layout's own items"),
        (["export-franka", str(PICK_AND_PLACE), "--stage", "4", "--out", str(tmp_path)], "'--stage': --stage 4: curriculum"),
        (["export-franka", str(PICK_AND_PLACE), "--mount", "pitch=3", "--out", str(tmp_path)], "'--mount': --mount: unknown key"),
        (["export-franka", str(tmp_path / "none.yaml"), "--out", str(tmp_path)], "none.yaml:1: <file>: "),
        (["import-franka", str(tmp_path / "none.json")], "none.json: cannot read"),
        (["import-franka", str(tmp_path / "none.json"), "--out", str(tmp_path)], f"'--out': {tmp_path} is a directory"),
    ]
    for args, start in cases:
        res = runner.invoke(app, args)
        code = 2 if start.startswith("'--") else 1  # a bad option value, else a bad file
        assert res.exit_code == code and isinstance(res.exception, SystemExit), (args, res.output, res.exception)
        assert res.stderr.startswith(f"error: coher-kit {args[0]}: ")
        assert start in res.stderr
        assert len(res.stderr.strip().splitlines()) == 1 and "Traceback" not in res.output
    assert not (tmp_path / "layout.json").exists()


def test_help_documents_the_mount_convention():
    res = runner.invoke(app, ["export-franka", "--help"], env={"COLUMNS": "200"})
    assert res.exit_code == 0
    text = " ".join(res.stdout.split())
    assert "Franka base pose in the TABLE frame" in text
    assert "x=-0.40,y=0,z=0,yaw=0" in text
