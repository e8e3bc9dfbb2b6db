"""Every bad input exits 1 with `FILE:LINE: path: message`, the exact message, and no traceback."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from coher_kit.cli import app

BAD = Path(__file__).parent / "bad"
runner = CliRunner()

# file -> the exact error lines (after "FILE:"), in output order
EXPECTED = {
    "syntax_error.yaml": ["6: <file>: YAML syntax error: while parsing a flow sequence expected ',' or ']', but got '<stream end>'"],
    "empty.yaml": ["1: <file>: file is empty; a curriculum is a YAML mapping"],
    "comment_only.yaml": ["1: <file>: file is empty; a curriculum is a YAML mapping"],
    "binary.yaml": ["3: <file>: not a UTF-8 text file (binary data at byte 8)"],
    "not_mapping.yaml": ["1: <root>: a curriculum must be a YAML mapping (key: value), got a list"],
    "misspelled_keys.yaml": [
        "10: episode_step: unknown key 'episode_step'; did you mean 'episode_steps'?",
        "15: stages[0].add[0]: missing required key 'size_m'",
        "15: stages[0].add[0].sise_m: unknown key 'sise_m'; did you mean 'size_m'?",
    ],
    "wrong_types.yaml": [
        "2: task: Input should be 'push', 'pick_and_place' or 'reach'; did you mean 'push'?",
        "3: episode_steps: Input should be a valid integer (got 'lots')",
        "9: gripper.start_m: too few values: item 2 is missing",
        "12: stages[0].delta: Input should be a valid number (got '0.9')",
        "13: stages[0].obstacles: Input should be a valid tuple (got {'name': 'box'})",
    ],
    "nan_inf.yaml": [
        "10: distance_threshold_m: Input should be a finite number (got nan)",
        "15: stages[0].add[0].size_m[0]: Input should be a finite number (got inf)",
    ],
    "negative_size.yaml": ["14: stages[0].add[0].size_m[1]: Input should be greater than 0"],
    "far_off_table.yaml": ["14: stages[0].add[0]: footprint of 'box' extends 2.850 m beyond the table edge"],
    "alias_bomb.yaml": ["1: <file>: document expands to more than 100000 YAML nodes (alias bomb?); refused"],
    "threshold_out_of_range.yaml": [
        "12: stages[0].delta: Input should be less than or equal to 1",
        "15: stages[1].delta: Input should be greater than 0",
    ],
    "name_pattern.yaml": [
        "1: name: name '3t' must start with a letter or _ and hold only letters, digits, _ . - (it names files and scene elements)",
        "14: stages[0].add[0].name: name 'box one' must start with a letter or _ and hold only letters, digits, _ . - "
        "(it names files and scene elements)",
    ],
    "stage_names.yaml": [
        "15: stages[0].add[1].name: duplicate obstacle name 'box'",
        "18: stages[1].remove[0]: unknown obstacle 'bxo' (present: box)",
        "19: stages[2].name: duplicate stage name 'one' (also stages[0])",
    ],
    "geometry.yaml": [
        "11: stages[0]: obstacles leave no free place in the object region",
        "14: stages[0].add[0]: 'lid' covers the whole object region",
        "16: stages[0].add[2]: 'at_gripper' overlaps the gripper start [0.0419, -0.0009, -0.045] (keep 0.05 m clear)",
        "17: stages[0].add[3].pos_m: bottom of 'sunk' is 0.050 m below the table top",
        "18: stages[1]: obstacles leave no free place in the object region",
    ],
    "bad_merge.yaml": ["2: <file>: YAML merge error: expected a mapping or list of mappings for merging, but found scalar"],
    "duplicate_key.yaml": ["10: <file>: duplicate key 'episode_steps' (first at line 3)"],
    "contact.yaml": [
        "6: object.condim: Input should be a valid integer (got 6.0)",
        "7: object.friction[1]: Input should be greater than or equal to 0",
        "16: stages[0].add[0].condim: condim must be one of 1, 3, 4, 6, not 2",
        "17: stages[0].add[1].condim: Input should be a valid integer (got True)",
        "17: stages[0].add[1].friction: too few values: item 2 is missing",
    ],
    "stage_object.yaml": [
        "16: stages[1].object.condim: condim must be one of 1, 3, 4, 6, not 5",
        "16: stages[1].object.friction[0]: Input should be greater than 0",
        "19: stages[2].object.mass_kg: unknown key 'mass_kg'; valid keys: condim, friction",
    ],
    "stage_object_reach.yaml": ["14: stages[1].object: this curriculum has no object (cube) to set contacts for"],
    "both_obstacles_and_add.yaml": ["11: stages[0]: give either 'obstacles' or 'add'/'remove', not both"],
    "reserved_name.yaml": [
        "15: stages[0].add[0].name: obstacle name 'table0' is used by the Fetch scene; pick another",
        "20: stages[1].add[0].name: obstacle name 'floor0' is used by the Fetch scene; pick another",
    ],
    "yaml11_numbers.yaml": [
        "5: distance_threshold_m: Input should be a valid number (got '5e-2'); YAML reads 5e-2 as text, write 5.0e-2",
        "14: stages[0].delta: Input should be a valid number (got '0.9e0'); YAML reads 0.9e0 as text, write 0.9e+0",
    ],
    "gripper_far.yaml": ["18: gripper.start_m: is 1.73e+308 m from the Fetch shoulder: not a place by the table"],
    "no_place.yaml": [
        "14: stages[0]: the env finds no place for the cube in the object region clear of the obstacles (shelf, block, "
        "block2; 4096 random tries, 1 mm clearance); enlarge the region or move the obstacles",
        "14: stages[0]: the env finds no place for the goal in the goal region clear of the obstacles (shelf, block, "
        "block2; 4096 random tries, 1 mm clearance); enlarge the region or move the obstacles",
    ],
}


def _errors(output: str, file: str) -> list[str]:
    prefix = f"{file}:"
    return [
        line[len(prefix):]
        for line in output.splitlines()
        if line.startswith(prefix) and ": warning: " not in line and not line.startswith(f"{file}: ")
    ]


def test_every_fixture_has_an_expectation():
    assert sorted(p.name for p in BAD.iterdir()) == sorted(EXPECTED)


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_bad_file_exact_messages(name):
    file = str(BAD / name)
    result = runner.invoke(app, ["validate", file])
    assert result.exit_code == 1, result.output
    assert isinstance(result.exception, SystemExit)  # no uncaught exception
    assert _errors(result.output, file) == EXPECTED[name]


def test_geometry_warnings_carry_fractions():
    file = str(BAD / "geometry.yaml")
    out = runner.invoke(app, ["validate", file]).output
    assert f"{file}:15: stages[0].add[1]: warning: 'partial' covers 17% of the goal region" in out
    assert f"{file}:18: stages[1]: warning: stage 'same' is identical to the previous stage" in out


def test_reach_goals_at_heights_are_checked_against_obstacles_that_reach_them(tmp_path):
    # reach goals have heights z_m: a box resting on the table in the goal region's footprint
    # covers part of it when it rises into that band (goal clearance 0.025 m), not when it stays below
    src = (BAD.parents[2] / "curricula" / "reach_wall.yaml").read_text()
    wall = "- {name: wall, size_m: [0.20, 0.02, 0.20], pos_m: [0.05, 0.08]}"
    assert wall in src
    cases = ((0.30, "warning: 'post' covers 8% of the goal region\n"),  # through the whole band [0.05, 0.25]
             (0.10, "warning: 'post' covers 8% of the goal region at some of its heights\n"),
             (0.028, "warning: 'post' covers 8% of the goal region at some of its heights\n"),
             (0.02, None))  # below the band and its clearance
    for height, line in cases:
        f = tmp_path / f"post_{height}.yaml"
        f.write_text(src.replace(wall, wall + f"\n      - {{name: post, size_m: [0.05, 0.05, {height}], pos_m: [0.0, 0.2]}}"))
        out = runner.invoke(app, ["validate", str(f)]).output
        assert (line in out) if line else "'post' covers" not in out, (height, out)


def test_a_box_over_a_whole_region_at_every_goal_height_is_an_error(tmp_path):
    src = (BAD / "no_place.yaml").read_text()
    two = ("      - {name: block, size_m: [0.25, 0.2, 0.2], pos_m: [-0.125, -0.225, 0.16]}\n"
           "      - {name: block2, size_m: [0.25, 0.2, 0.2], pos_m: [0.125, -0.225, 0.16]}")
    assert two in src
    f = tmp_path / "one_block.yaml"
    f.write_text(src.replace(two, "      - {name: block, size_m: [0.5, 0.2, 0.2], pos_m: [0.0, -0.225, 0.16]}"))
    out = runner.invoke(app, ["validate", str(f)]).output
    assert f"{f}:18: stages[0].add[1]: 'block' covers the whole goal region" in out
    assert "no place for the goal" not in out  # said once
    f.write_text(src.replace(two, "      - {name: block, size_m: [0.5, 0.2, 0.2], pos_m: [0.0, -0.225, 0.2]}"))
    out = runner.invoke(app, ["validate", str(f)]).output  # from 0.10 up: goals below it are free
    assert "'block' covers 100% of the goal region at some of its heights" in out and "covers the whole" not in out


def test_a_gripper_start_out_of_reach_is_a_warning(tmp_path):
    src = (BAD.parents[2] / "curricula" / "reach_wall.yaml").read_text()
    f = tmp_path / "far.yaml"
    f.write_text(src.replace("start_m: [0.0418, -0.0009, 0.155]", "start_m: [0.0, -0.9, 0.5]"))
    r = runner.invoke(app, ["validate", str(f)])
    assert r.exit_code == 0, r.output
    assert (f"{f}:17: gripper.start_m: warning: is 1.012 m from the Fetch shoulder, beyond its 0.998 m reach "
            "(the arm stops short of it)") in r.output


def test_missing_file_and_directory(tmp_path):
    missing = str(tmp_path / "nope.yaml")
    result = runner.invoke(app, ["validate", missing, str(tmp_path)])
    assert result.exit_code == 1
    assert f"{missing}:1: <file>: no such file" in result.output
    assert f"{tmp_path}:1: <file>: is a directory, not a curriculum file" in result.output


def test_huge_file_is_refused_quickly(tmp_path):
    # generated here rather than committed: 1.1 MB of valid-looking YAML
    huge = tmp_path / "huge.yaml"
    huge.write_text("name: t\n" + "# padding\n" * 110_000)
    result = runner.invoke(app, ["validate", str(huge)])
    assert result.exit_code == 1
    assert f"{huge}:1: <file>: file is {huge.stat().st_size} bytes; curriculum files are limited to 1048576 bytes" in result.output


def test_deep_nesting_is_refused(tmp_path):
    deep = tmp_path / "deep.yaml"
    deep.write_text("a: " + "[" * 5000 + "]" * 5000 + "\n")
    result = runner.invoke(app, ["validate", str(deep)])
    assert result.exit_code == 1
    assert f"{deep}:1: <file>: YAML nesting is too deep" in result.output


def test_usage_errors_exit_2():
    assert runner.invoke(app, ["validate"]).exit_code == 2
    assert runner.invoke(app, ["validate", "--format", "xml", "curricula/push.yaml"]).exit_code == 2


def test_real_process_prints_no_traceback():
    files = [str(BAD / n) for n in ("alias_bomb.yaml", "binary.yaml", "wrong_types.yaml", "syntax_error.yaml")]
    proc = subprocess.run(
        [sys.executable, "-m", "coher_kit.cli", "validate", *files], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 1
    assert "Traceback" not in proc.stdout + proc.stderr
    for f in files:
        assert any(line.startswith(f + ":") for line in proc.stderr.splitlines())


def test_json_format_lists_every_problem():
    import json

    file = str(BAD / "misspelled_keys.yaml")
    result = runner.invoke(app, ["validate", "--format", "json", file])
    assert result.exit_code == 1
    doc = json.loads(result.stdout)
    assert doc[0]["file"] == file and doc[0]["valid"] is False
    assert [(p["line"], p["path"]) for p in doc[0]["problems"]] == [
        (10, "episode_step"), (15, "stages[0].add[0]"), (15, "stages[0].add[0].sise_m")
    ]
