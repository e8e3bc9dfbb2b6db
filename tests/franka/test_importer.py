"""export -> import round trips, and a measured (edited) layout coming back as a curriculum."""

from __future__ import annotations

import json

import numpy as np
import pytest

from coher_kit.curriculum.loader import load_curriculum
from coher_kit.franka._io import select_stage
from coher_kit.franka.export import export_franka, import_franka, load_layout_file
from coher_kit.franka.importer import LayoutImportError
from coher_kit.franka.mounting import DEFAULT_MOUNTING, Mounting

from tests.franka.conftest import PICK_AND_PLACE, ROOT


def assert_same_stage(src_cur, src_stage, cur, tol=2e-5):
    """The imported one-stage curriculum describes the same scene as the source stage."""
    (st,) = cur.resolved_stages()
    assert st.name == src_stage.name and st.delta == src_stage.delta
    assert [o.name for o in st.obstacles] == [o.name for o in src_stage.obstacles]
    for a, b in zip(st.obstacles, src_stage.obstacles):
        np.testing.assert_allclose(a.center_m, b.center_m, atol=tol)
        np.testing.assert_allclose(a.size_m, b.size_m, atol=tol)
        assert abs(a.yaw_deg - b.yaw_deg) < 1e-3
        assert a.rgba == b.rgba
        assert (a.condim, a.friction) == (b.condim, b.friction)  # simulation settings survive
    assert cur.table == src_cur.table
    for part in ("object", "goal"):
        ra, rb = getattr(cur, part).region, getattr(src_cur, part).region
        np.testing.assert_allclose(ra.x_m, rb.x_m, atol=tol)
        np.testing.assert_allclose(ra.y_m, rb.y_m, atol=tol)
        assert (ra.z_m is None) == (rb.z_m is None)
    np.testing.assert_allclose(cur.gripper.start_m, src_cur.gripper.start_m, atol=tol)
    assert cur.object.half_size_m == src_cur.object.half_size_m
    # the cube's contacts as they are in the source stage (a stage's `object` changes included)
    assert (st.object_condim, st.object_friction) == (src_stage.object_condim, src_stage.object_friction)
    assert cur.goal.air_probability == src_cur.goal.air_probability
    assert cur.goal.air_height_m == src_cur.goal.air_height_m
    assert (cur.task, cur.episode_steps, cur.distance_threshold_m) == (
        src_cur.task, src_cur.episode_steps, src_cur.distance_threshold_m)  # fmt: skip
    assert cur.evaluation == src_cur.evaluation


@pytest.mark.parametrize(
    "mount", [DEFAULT_MOUNTING, Mounting(-0.55, 0.12, -0.03, 30.0), Mounting(0.9, -0.2, 0.1, -135.0)]
)
def test_round_trip_every_stage(tmp_path, pick_and_place, mount):
    for index in (1, 3):
        out = tmp_path / f"s{index}"
        export_franka(PICK_AND_PLACE, index, out, mount)
        path, warnings = import_franka(out / "layout.json")
        assert path == out / "pick_and_place_as_built.yaml"
        # Only the source curriculum's own warning: nothing was measured differently.
        assert warnings == ["object.region: a cube sampled at its edge hangs over the table edge"]
        cur = load_curriculum(path)  # the real loader reads the written file back
        assert_same_stage(pick_and_place, select_stage(pick_and_place, index), cur)


def test_round_trip_push_with_yawed_obstacle(tmp_path):
    # push.yaml puts obstacles without z (resting); a yawed copy checks yaw and resting survive.
    src = ROOT / "curricula" / "push.yaml"
    text = src.read_text().replace("pos_m: [0.00, -0.10], condim: 6}", "pos_m: [0.00, -0.10], yaw_deg: 25.0}")
    text = text.replace("  condim: 3 ", "  friction: [0.9, 0.004, 0.0002]\n  condim: 3 ")
    assert "yaw_deg: 25.0" in text and "friction: [0.9" in text
    (tmp_path / "push_yaw.yaml").write_text(text)
    cur = load_curriculum(tmp_path / "push_yaw.yaml")
    assert cur.object.friction == (0.9, 0.004, 0.0002) and cur.object.condim == 3
    # stage 2 on, the cube has condim 6; the friction set on `object` carries through
    assert cur.resolved_stages()[-1].object_condim == 6
    assert cur.resolved_stages()[-1].object_friction == (0.9, 0.004, 0.0002)
    assert [o.condim for o in cur.resolved_stages()[-1].obstacles] == [6, 6, None]
    export_franka(tmp_path / "push_yaw.yaml", None, tmp_path / "out", Mounting(-0.4, 0.0, 0.0, 10.0))
    path, _ = import_franka(tmp_path / "out" / "layout.json", tmp_path / "back.yaml")
    back = load_curriculum(path)
    assert_same_stage(cur, cur.resolved_stages()[-1], back)
    assert (back.object.condim, back.object.friction) == (6, (0.9, 0.004, 0.0002))  # as-built: the last stage's
    assert back.resolved_stages()[0].obstacles[-1].yaw_deg == pytest.approx(25.0)
    assert len(back.stages[0].obstacles[0].pos_m) == 2  # still resting on the table


def _edit(layout_path, fn):
    doc = json.loads(layout_path.read_text())
    fn(doc)
    layout_path.write_text(json.dumps(doc))


def _item(doc, name):
    return next(it for it in doc["items"] if it["name"] == name)


def test_measured_positions_come_back_in_the_table_frame(stage4_export, tmp_path):
    _, out = stage4_export
    layout = tmp_path / "layout.json"
    layout.write_text((out / "layout.json").read_text())

    def measured(doc):
        # The person measured obstacle2 2 cm closer to the robot and 1 cm lower (0.89 m).
        ob = _item(doc, "obstacle2")
        ob["center_m"] = [0.53, -0.10, 0.445]
        ob["size_m"] = [0.2, 0.02, 0.89]

    _edit(layout, measured)
    path, warnings = import_franka(layout)
    assert any(w.startswith("import read center_m/size_m/yaw_deg; the derived min/max corners of obstacle2 ") for w in warnings)
    st = load_curriculum(path).resolved_stages()[0]
    ob2 = {o.name: o for o in st.obstacles}["obstacle2"]
    np.testing.assert_allclose(ob2.center_m, (0.13, -0.10, 0.445), atol=1e-6)
    assert ob2.size_m[2] == pytest.approx(0.89)


def test_a_moved_table_redefines_the_frame(stage4_export, tmp_path):
    _, out = stage4_export
    layout = tmp_path / "layout.json"
    layout.write_text((out / "layout.json").read_text())

    def moved(doc):  # the whole real scene stands 3 cm further to the robot's left
        for it in doc["items"]:
            it["center_m"][1] += 0.03
            it.pop("min_corner_m"), it.pop("max_corner_m")

    _edit(layout, moved)
    path, warnings = import_franka(layout)
    assert any(w.startswith("table: measured 30.0 mm") for w in warnings)
    cur = load_curriculum(path)
    # Relative to the table nothing moved, so the curriculum stage is the original one.
    pp = load_curriculum(PICK_AND_PLACE)
    assert_same_stage(pp, pp.resolved_stages()[3], cur)


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda d: d["items"].pop(0), "items: no item of kind 'table'"),
        (lambda d: _item(d, "obstacle0").update(size_m=[0.2, -0.02, 0.5]), "items[1].size_m[1]: Input should be"),
        (lambda d: _item(d, "obstacle0").update(size_m=[0.2, 0.0, 0.5]), "stages[0].obstacles[0].size_m[1]"),
        (lambda d: _item(d, "obstacle0").update(center_m=[0.5, 0.1]), "items[1].center_m"),
        (lambda d: _item(d, "obstacle0").update(colour="red"), "items[1].colour: Extra inputs are not permitted"),
        (lambda d: d.update(version=2), "version: Input should be 1"),
        (lambda d: d["mounting"].update(x_m="abc"), "mounting.x_m: Input should be a valid number"),
        (lambda d: d["settings"].update(task="fly"), "settings.task: Input should be 'push', 'pick_and_place' or 'reach'"),
        (lambda d: d["mounting"].pop("yaw_deg"), "mounting.yaw_deg: Field required"),
    ],
)
def test_bad_layouts_give_one_line(stage4_export, tmp_path, edit, message):
    _, out = stage4_export
    layout = tmp_path / "layout.json"
    layout.write_text((out / "layout.json").read_text())
    _edit(layout, edit)
    with pytest.raises(LayoutImportError) as e:
        import_franka(layout)
    assert message in str(e.value) and "\n" not in str(e.value)
    assert str(e.value).startswith(str(layout))


def test_edited_source_fields_stay_in_the_header_comment(stage4_export, tmp_path):
    _, out = stage4_export
    layout = tmp_path / "layout.json"
    layout.write_text((out / "layout.json").read_text())
    _edit(layout, lambda d: d["source"].update(curriculum_path="x.yaml\nname: injected\r\ntask: reach"))
    path, _ = import_franka(layout)
    cur = load_curriculum(path)
    assert cur.name != "injected" and cur.task == "pick_and_place"
    assert "x.yaml name: injected task: reach" in path.read_text().splitlines()[1]


def test_load_layout_file_reports_json_line(tmp_path):
    bad = tmp_path / "layout.json"
    bad.write_text('{\n  "format": \n}')
    with pytest.raises(LayoutImportError, match=r"layout.json:3: not valid JSON"):
        load_layout_file(bad)
