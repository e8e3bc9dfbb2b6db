"""The Franka export as a builder and other tools meet it: a stated measurement tolerance with mm
messages, glTF's Y-up GLB, sheet labels that name their item and do not overlap, one numbering,
and validate and export-franka agreeing on Fetch's push start."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from coher_kit.cli import app
from coher_kit.curriculum.loader import check_file, load_curriculum
from coher_kit.franka.export import export_franka, import_franka
from coher_kit.franka.importer import LayoutImportError
from coher_kit.franka.layout import read_layout
from coher_kit.franka.mounting import DEFAULT_MOUNTING
from tests.franka.conftest import PICK_AND_PLACE, ROOT

PUSH = ROOT / "curricula" / "push.yaml"


def _flush_and_off_square(layout: Path, yaw_table_deg: float = 1.0) -> float:
    """Put obstacle0 flush with the table's +y edge, turned yaw_table_deg: returns its overhang, m."""
    doc = read_layout(layout)
    mount = doc.table_mounting()
    table = doc.item("table")
    hy = table.size_m[1] / 2
    raw = json.loads(layout.read_text())
    ob = next(it for it in raw["items"] if it["name"] == "obstacle0")
    w, d, _ = ob["size_m"]
    centre_t = mount.point_to_table(ob["center_m"])
    centre_t[1] = hy - d / 2
    ob["center_m"] = [float(v) for v in mount.point_to_base(centre_t)]
    ob["yaw_deg"] = float(mount.yaw_to_base(yaw_table_deg))
    layout.write_text(json.dumps(raw))
    a = math.radians(yaw_table_deg)
    return (w / 2) * math.sin(a) + (d / 2) * math.cos(a) - d / 2


def test_a_wall_flush_with_the_edge_and_a_degree_off_square_is_within_the_tolerance(stage4_export, tmp_path):
    _, out = stage4_export
    layout = tmp_path / "layout.json"
    layout.write_text((out / "layout.json").read_text())
    over = _flush_and_off_square(layout)
    assert 0.0005 < over < 0.005
    path, warnings = import_franka(layout, tmp_path / "as_built.yaml")
    mm = f"{over * 1e3:.1f} mm"
    assert f"obstacle0: measured {mm} beyond the table edge, within the 5.0 mm measurement tolerance: " \
           f"moved {mm} inward onto the table" in warnings
    cur, problems = check_file(path)  # the as-built file is a valid curriculum
    assert cur is not None, [p.format() for p in problems]
    with pytest.raises(LayoutImportError, match=rf"obstacle0: measured {mm} beyond the table edge, more than the "
                                                r"1.0 mm measurement tolerance \(check the measurement, or give --tolerance-mm\)"):
        import_franka(layout, tmp_path / "strict.yaml", tolerance_m=0.001)
    r = CliRunner().invoke(app, ["import-franka", str(layout), "--out", str(tmp_path / "cli.yaml"), "--tolerance-mm", "1"])
    assert r.exit_code == 1 and r.stderr.startswith(f"error: coher-kit import-franka: {layout}: obstacle0: measured {mm}")


def test_a_centre_moved_as_the_sheet_says_is_a_note_not_a_warning(stage4_export, tmp_path):
    _, out = stage4_export
    layout = tmp_path / "layout.json"
    raw = json.loads((out / "layout.json").read_text())
    ob = next(it for it in raw["items"] if it["name"] == "obstacle2")
    ob["center_m"][0] -= 0.012  # measured 12 mm closer; the derived corners are left as exported
    layout.write_text(json.dumps(raw))
    r = CliRunner().invoke(app, ["import-franka", str(layout), "--out", str(tmp_path / "b.yaml")])
    assert r.exit_code == 0, r.output
    lines = r.stderr.strip().splitlines()
    assert lines[0] == ("note: coher-kit import-franka: import read center_m/size_m/yaw_deg; the derived "
                        "min/max corners of obstacle2 (up to 12.0 mm off them) were ignored, as layout.json's note says")
    # the only warning is the shipped curriculum's own (its cube region reaches the table edge)
    assert lines[1:] == ["warning: coher-kit import-franka: object.region: a cube sampled at its edge hangs over the table edge"]


def test_validate_and_export_agree_on_fetchs_push_start(tmp_path):
    cur, problems = check_file(PUSH)
    assert cur is not None and not any("gripper" in p.format() for p in problems)
    res = export_franka(PUSH, 0, tmp_path / "push", DEFAULT_MOUNTING)
    assert not any("gripper" in w for w in res.warnings)
    assert res.notes == ("gripper_start: the gripper start is 45.0 mm below the table top, as in Fetch's push set-up: "
                         "a mocap target that the table stops (the simulated gripper settles on the table top); "
                         "start the real gripper above the table",)
    deeper = tmp_path / "deeper.yaml"
    deeper.write_text(PUSH.read_text().replace("start_m: [0.0419, -0.0009, -0.045]", "start_m: [0.0419, -0.0009, -0.08]"))
    _, problems = check_file(deeper)
    msg = "the gripper start is 80.0 mm below the table top, deeper than Fetch's push set-up (45 mm)"
    assert any(p.severity == "warning" and msg in p.format() for p in problems)
    res = export_franka(deeper, 0, tmp_path / "deeper", DEFAULT_MOUNTING)
    assert any(msg in w for w in res.warnings) and res.notes == ()


def test_the_glb_is_y_up(stage4_export):
    import trimesh

    _, out = stage4_export
    glb = trimesh.load(out / "meshes" / "scene.glb")
    lo, hi = glb.bounds
    # base frame (x, y, z) -> glTF (x, z, -y): the 0.9 m wall stands along +Y
    np.testing.assert_allclose([lo, hi], [(0.15, -0.40, -0.35), (0.65, 0.90, 0.35)], atol=1e-6)
    assert glb.graph.transforms.parents["table"] == "panda_link0"


def test_sheet_labels_name_their_item_and_do_not_overlap(stage4_export):
    from coher_kit.franka.sheet import DIM_COLOUR, sheet_figure

    doc, _ = stage4_export
    fig = sheet_figure(doc.layout)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    top = fig.axes[0]
    dims = [t for t in top.texts if t.get_color() in (DIM_COLOUR, "#aa3377")]
    names = [it.name for it in doc.layout.of_kind("obstacle")]
    assert len(dims) == 3 * len(names)
    for t in dims:
        assert any(t.get_text().startswith(f"{n}: ") for n in names), t.get_text()
        assert t.get_text().endswith(("from near edge", "from right edge", "from base axis"))
    boxes = [t.get_window_extent(renderer) for t in dims]
    for i, a in enumerate(boxes):
        for j in range(i):
            assert not a.overlaps(boxes[j]), (dims[i].get_text(), dims[j].get_text())
    for elevation in fig.axes[1:3]:  # heights: each names its obstacle; no label over another
        texts = [t for t in elevation.texts if t.get_text()]
        tall = [t for t in texts if t.get_text().endswith(" tall")]
        assert sorted(t.get_text().split(":")[0] for t in tall) == sorted(names)
        boxes = [t.get_window_extent(renderer) for t in texts]
        for i, a in enumerate(boxes):
            for j in range(i):
                assert not a.overlaps(boxes[j]), (texts[i].get_text(), texts[j].get_text())
    assert "paper: stage" not in fig._suptitle.get_text() and "stage 3 'tall_wall'" in fig._suptitle.get_text()
    assert "stage_number" not in (json.loads(Path(doc.files[0]).read_text())["source"])
