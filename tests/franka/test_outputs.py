"""The sheet, meshes and MoveIt scene of stage 4 are written and parse, with the right numbers."""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import trimesh
import yaml

from coher_kit.franka.moveit import scene_name

SVG_NS = "{http://www.w3.org/2000/svg}"


def test_sheet_svg_is_xml_with_every_obstacle_height(stage4_export):
    _, out = stage4_export
    root = ET.parse(out / "sheet.svg").getroot()
    assert root.tag == f"{SVG_NS}svg"
    texts = [t for t in ("".join(el.itertext()) for el in root.iter(f"{SVG_NS}text")) if t]
    joined = "\n".join(texts)
    # Fig. 5: the walls' heights appear in the elevations, each with its name.
    for name, height in (("obstacle0", "0.500"), ("obstacle1", "0.300"), ("obstacle2", "0.900")):
        assert f"{name}{height} m" in joined.replace("\n", "") or f"{name}\n{height} m" in joined
        assert sum(t == f"{name}: {height} tall" for t in texts) >= 2  # one height arrow in each elevation
    # Top view: obstacle0's centre is 0.400 m from the near edge and 0.400 m from the right edge;
    # obstacle2's is 0.250 m from the right edge and -0.100 m off the robot base axis.
    for label in ("obstacle0: 0.400 from near edge", "obstacle0: 0.400 from right edge", "obstacle2: 0.250 from right edge",
                  "obstacle2: -0.100 from base axis"):
        assert label in texts
    assert "robot base axis (x)" in texts and "table near edge (robot side)" in texts


def test_sheet_pdf_has_one_page(stage4_export):
    _, out = stage4_export
    data = (out / "sheet.pdf").read_bytes()
    assert data.startswith(b"%PDF-")
    assert len(re.findall(rb"/Type\s*/Page\b", data)) == 1
    assert re.search(rb"/Count\s+1\b", data)


def test_sheet_bytes_are_stable(stage4_export, tmp_path):
    from coher_kit.franka.sheet import write_sheet

    result, out = stage4_export
    write_sheet(result.layout, tmp_path)
    for name in ("sheet.svg", "sheet.pdf"):
        assert (tmp_path / name).read_bytes() == (out / name).read_bytes()


def test_meshes_load_at_the_layout_boxes(stage4_export):
    result, out = stage4_export
    boxes = {it.name: it for it in result.layout.items if it.kind in ("table", "obstacle")}
    assert set(boxes) == {"table", "obstacle0", "obstacle1", "obstacle2"}
    for name, it in boxes.items():
        mesh = trimesh.load(out / "meshes" / f"{name}.stl")
        assert mesh.is_watertight
        np.testing.assert_allclose(mesh.bounds, [it.min_corner_m, it.max_corner_m], atol=1e-6)
        assert mesh.volume == pytest.approx(math.prod(it.size_m), rel=1e-6)
    scene_stl = trimesh.load(out / "meshes" / "scene.stl")
    assert scene_stl.volume == pytest.approx(sum(math.prod(it.size_m) for it in boxes.values()), rel=1e-6)
    glb = trimesh.load(out / "meshes" / "scene.glb")
    assert isinstance(glb, trimesh.Scene)
    assert set(glb.geometry) == set(boxes)
    # glTF is Y-up: base frame (x, y, z) -> (x, z, -y)
    np.testing.assert_allclose(glb.bounds, [(0.15, -0.40, -0.35), (0.65, 0.90, 0.35)], atol=1e-6)
    # Obstacles keep their magenta colour in the GLB.
    colour = glb.geometry["obstacle2"].visual.face_colors[0]
    assert tuple(colour) == (255, 0, 255, 255)


def _read_scene(text: str) -> tuple[str, dict]:
    """Read a MoveIt .scene as PlanningScene::loadGeometryFromStream does (new format)."""
    lines = text.splitlines()
    name, tokens = lines[0], " ".join(lines[1:]).split()
    objects, i = {}, 0
    while tokens[i] != ".":
        assert tokens[i] == "*"
        oid = tokens[i + 1]
        pose = [float(v) for v in tokens[i + 2:i + 9]]
        n, i = int(tokens[i + 9]), i + 10
        shapes = []
        for _ in range(n):
            assert tokens[i] == "box"
            dims = [float(v) for v in tokens[i + 1:i + 4]]
            shape_pose = [float(v) for v in tokens[i + 4:i + 11]]
            rgba = [float(v) for v in tokens[i + 11:i + 15]]
            shapes.append((dims, shape_pose, rgba))
            i += 15
        n_sub = int(tokens[i])
        assert n_sub == 0
        i += 1
        objects[oid] = (pose, shapes)
    assert i == len(tokens) - 1
    return name, objects


def test_moveit_scene_text(stage4_export):
    result, out = stage4_export
    name = scene_name(result.layout)
    scene_name_read, objects = _read_scene((out / "moveit" / f"{name}.scene").read_text())
    assert scene_name_read == "pick_and_place_tall_wall"
    assert list(objects) == ["table", "obstacle0", "obstacle1", "obstacle2"]
    pose, [(dims, shape_pose, rgba)] = objects["obstacle1"]
    assert pose == [0.3, 0.05, 0.15, 0.0, 0.0, 0.0, 1.0]
    assert dims == [0.3, 0.02, 0.3]  # FULL side lengths
    assert shape_pose == [0, 0, 0, 0, 0, 0, 1] and rgba == [1, 0, 1, 1]


def test_moveit_collision_objects_yaml(stage4_export):
    _, out = stage4_export
    msg = yaml.safe_load((out / "moveit" / "collision_objects.yaml").read_text())
    assert msg["is_diff"] is True
    objs = {o["id"]: o for o in msg["world"]["collision_objects"]}
    assert set(objs) == {"table", "obstacle0", "obstacle1", "obstacle2"}
    o = objs["obstacle2"]
    assert o["header"]["frame_id"] == "panda_link0"
    assert o["operation"] == 0
    assert o["primitives"] == [{"type": 1, "dimensions": [0.2, 0.02, 0.9]}]
    assert o["pose"]["position"] == {"x": 0.55, "y": -0.1, "z": 0.45}
    assert o["pose"]["orientation"] == {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
    assert objs["table"]["primitives"][0]["dimensions"] == [0.5, 0.7, 0.4]


def test_moveit_yawed_box_quaternion(tmp_path, pick_and_place):
    from coher_kit.franka._io import select_stage
    from coher_kit.franka.layout import build_layout
    from coher_kit.franka.mounting import Mounting
    from coher_kit.franka.moveit import planning_scene_msg

    doc = build_layout(pick_and_place, select_stage(pick_and_place, 3), Mounting(-0.4, 0, 0, 40.0), "p", "0" * 64)
    q = planning_scene_msg(doc)["world"]["collision_objects"][1]["pose"]["orientation"]
    assert math.degrees(2 * math.atan2(q["z"], q["w"])) == pytest.approx(-40.0)
    assert q["x"] == q["y"] == 0.0


def test_a_second_export_into_the_folder_leaves_no_file_of_the_first(tmp_path):
    from coher_kit.franka.export import export_franka, export_paths
    from coher_kit.franka.mounting import DEFAULT_MOUNTING

    from tests.franka.conftest import PICK_AND_PLACE

    first = export_franka(PICK_AND_PLACE, 3, tmp_path, DEFAULT_MOUNTING)
    assert export_paths(first.layout, tmp_path) == set(first.files)  # the list matches the writers
    (tmp_path / "notes.txt").write_text("measured on Monday")  # not the export's: stays
    second = export_franka(PICK_AND_PLACE, 0, tmp_path, DEFAULT_MOUNTING)
    gone = set(first.files) - set(second.files)
    assert any(p.suffix == ".scene" for p in gone) and any(p.suffix == ".stl" for p in gone)  # stage 3's own
    left = {p for p in tmp_path.rglob("*") if p.is_file()}
    assert left == set(second.files) | {tmp_path / "notes.txt"}
