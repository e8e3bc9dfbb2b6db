"""Golden test of the layout: the paper's pick-and-place stage 4 in the Franka base frame."""

from __future__ import annotations

import csv
import io
import json

import numpy as np
import pytest

from coher_kit.curriculum.models import Curriculum
from coher_kit.franka._io import StageError, select_stage
from coher_kit.franka.layout import LayoutDoc, build_layout, layout_csv
from coher_kit.franka.mounting import DEFAULT_MOUNTING, Mounting

# paper-facts, PickAndPlace table: centre in the Franka base frame and FULL size (w x d x h), metres.
PAPER_STAGE4 = {
    "obstacle0": ((0.55, 0.05, 0.25), (0.20, 0.02, 0.50)),
    "obstacle1": ((0.30, 0.05, 0.15), (0.30, 0.02, 0.30)),
    "obstacle2": ((0.55, -0.10, 0.45), (0.20, 0.02, 0.90)),
}


def test_stage4_golden(stage4_export):
    result, out = stage4_export
    doc = LayoutDoc.model_validate(json.loads((out / "layout.json").read_text()))
    obstacles = doc.of_kind("obstacle")
    assert [o.name for o in obstacles] == list(PAPER_STAGE4)
    for o in obstacles:
        centre, size = PAPER_STAGE4[o.name]
        np.testing.assert_allclose(o.center_m, centre, atol=1e-9)
        np.testing.assert_allclose(o.size_m, size, atol=1e-9)
        assert o.yaw_deg == 0.0
        # Fig. 5: the walls stand on the table and are 0.5, 0.3 and 0.9 m tall.
        assert o.bottom_above_table_m == 0.0
        assert o.height_above_table_m == pytest.approx(size[2])
        np.testing.assert_allclose(o.min_corner_m, np.subtract(centre, np.divide(size, 2)), atol=1e-9)
        np.testing.assert_allclose(o.max_corner_m, np.add(centre, np.divide(size, 2)), atol=1e-9)
    table = doc.item("table")
    np.testing.assert_allclose(table.center_m, (0.40, 0.0, -0.20))
    assert doc.table_top_z_m == 0.0
    # Authors' gripper start, paper-facts: (0.40, 0.25, 0.16) in the Franka base frame.
    np.testing.assert_allclose(doc.item("gripper_start").center_m, (0.40, 0.25, 0.16))
    np.testing.assert_allclose(doc.item("object_region").min_corner_m[:2], (0.25, 0.15))
    np.testing.assert_allclose(doc.item("goal_region").max_corner_m[:2], (0.60, -0.15))
    assert (doc.source.stage_index, doc.source.stage_name) == (3, "tall_wall")
    assert len(doc.source.curriculum_sha256) == 64
    assert doc.frame["name"] == "panda_link0" and doc.units == {"length": "m", "angle": "deg"}
    np.testing.assert_allclose(np.asarray(doc.transform["table_to_base"])[:3, 3], (0.40, 0.0, 0.0))


def test_stage4_warns_only_about_the_top_of_the_tall_wall(stage4_export):
    # The 0.9 m wall's far top corner is the one thing beyond the 0.855 m reach sphere.
    result, _ = stage4_export
    assert len(result.warnings) == 1
    assert result.warnings[0].startswith("obstacle2 (obstacle): corner (0.650, -0.110, 0.900)")


def test_csv_matches_json(stage4_export):
    result, out = stage4_export
    rows = list(csv.DictReader(io.StringIO((out / "layout.csv").read_text())))
    assert [r["name"] for r in rows] == [it.name for it in result.layout.items]
    for r, it in zip(rows, result.layout.items):
        assert r["frame"] == "panda_link0"
        np.testing.assert_allclose([float(r[f"center_{a}_m"]) for a in "xyz"], it.center_m, atol=1e-4)
        np.testing.assert_allclose([float(r[f"size_{a}_m"]) for a in "xyz"], it.size_m, atol=1e-4)
        assert float(r["height_above_table_m"]) == pytest.approx(it.height_above_table_m, abs=1e-4)


def _tiny(obstacles, **extra) -> Curriculum:
    data = {
        "name": "tiny", "task": "push", "episode_steps": 50,
        "object": {"region": {"x_m": [-0.1, 0.0], "y_m": [0.1, 0.2]}},
        "goal": {"region": {"x_m": [0.0, 0.1], "y_m": [-0.2, -0.1]}},
        "gripper": {"start_m": [0.0, 0.0, 0.1]},
        "stages": [{"name": "only", "delta": 0.9, "obstacles": obstacles}],
    }  # fmt: skip
    data.update(extra)
    return Curriculum.model_validate(data)


def test_warnings_for_reach_below_table_and_floating():
    cur = _tiny([
        {"name": "sunk", "size_m": [0.1, 0.1, 0.1], "pos_m": [0.0, 0.0, 0.02]},
        {"name": "floating", "size_m": [0.1, 0.1, 0.1], "pos_m": [-0.1, 0.0, 0.2]},
    ])  # fmt: skip
    doc = build_layout(cur, select_stage(cur, None), DEFAULT_MOUNTING, "tiny.yaml", "0" * 64)
    text = "\n".join(doc.warnings)
    assert "sunk (obstacle): its bottom is 0.030 m below the table top" in text
    assert "floating: its bottom is 0.150 m above the table top" in text
    assert "reach" not in text
    # The same scene with the robot 0.5 m further back: the far table corners leave the reach.
    far = build_layout(cur, select_stage(cur, None), Mounting(-0.9, 0, 0, 0), "tiny.yaml", "0" * 64)
    assert any(w.startswith("table (table): corner") and "reach" in w for w in far.warnings)


def test_yawed_mounting_keeps_the_geometry(pick_and_place):
    st = select_stage(pick_and_place, "tall_wall")
    m = Mounting(-0.45, 0.1, -0.05, 30.0)
    doc = build_layout(pick_and_place, st, m, "p.yaml", "0" * 64)
    ob = doc.item("obstacle2")
    assert ob.yaw_deg == -30.0
    np.testing.assert_allclose(m.point_to_table(ob.center_m), (0.15, -0.10, 0.45), atol=1e-6)
    assert doc.table_top_z_m == pytest.approx(0.05)
    assert ob.height_above_table_m == pytest.approx(0.9)
    # The yawed wall's axis-aligned bounds grow with the rotation: 0.2 x 0.02 turned by 30 deg.
    dx = ob.max_corner_m[0] - ob.min_corner_m[0]
    assert dx == pytest.approx(0.2 * np.cos(np.radians(30)) + 0.02 * np.sin(np.radians(30)), abs=1e-5)


def test_stage_selection(pick_and_place):
    assert select_stage(pick_and_place, None).name == "tall_wall"
    assert select_stage(pick_and_place, "0").name == "open_table"
    assert select_stage(pick_and_place, 3).name == "tall_wall"
    assert select_stage(pick_and_place, "low_wall").index == 2
    for bad in ("-1", "4", "nope"):
        with pytest.raises(StageError, match=r"has stages 0\.\.3 \(or give a stage name: open_table, high_wall"):
            select_stage(pick_and_place, bad)


def test_csv_has_units_in_every_numeric_column(stage4_export):
    result, _ = stage4_export
    header = layout_csv(result.layout).splitlines()[0].split(",")
    numeric = header[3:]
    assert all(h.endswith("_m") or h.endswith("_deg") for h in numeric)
