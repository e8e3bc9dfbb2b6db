"""The conversion module: MuJoCo half sizes/matrices/rgba -> viser full extents/wxyz/float colours."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from coher_kit.curriculum.loader import load_curriculum
from coher_kit.curriculum.models import Curriculum
from coher_kit.frames import FETCH_WORLD_FROM_TABLE_M, yaw_quat_wxyz
from coher_kit.preview import convert
from coher_kit.sim.compiler import GOAL_REGION_RGBA, OBJECT_REGION_RGBA, compile_stage
from coher_kit.sim.export import model_from_root

REPO = Path(__file__).resolve().parents[2]

SMALL_XML = """
<mujoco>
  <asset>
    <material name="red_mat" rgba="0.9 0.1 0.1 1"/>
    <mesh name="tetra" vertex="0 0 0  0.2 0 0  0 0.1 0  0 0 0.3"/>
  </asset>
  <worldbody>
    <geom name="ground" type="plane" size="2 1 0.1"/>
    <body name="wall" pos="1 2 0.5" euler="0 0 90">
      <geom name="wall" type="box" size="0.1 0.2 0.3" rgba="1 0 1 1"/>
    </body>
    <geom name="painted" type="box" size="0.05 0.05 0.05" pos="0 0 1" material="red_mat"/>
    <geom name="own_colour" type="box" size="0.05 0.05 0.05" pos="0 0 2" material="red_mat" rgba="0 1 0 0.5"/>
    <geom name="hidden_group" type="box" size="0.05 0.05 0.05" group="3"/>
    <geom name="transparent" type="sphere" size="0.05" rgba="1 1 1 0"/>
    <geom name="ball" type="sphere" size="0.07" pos="0.3 0 0"/>
    <geom name="pill" type="capsule" size="0.02 0.1" pos="0.6 0 0"/>
    <geom name="can" type="cylinder" size="0.03 0.05" pos="0.9 0 0"/>
    <body name="tip" pos="0 -1 0.2" euler="30 0 0">
      <freejoint/>
      <geom name="tetra" type="mesh" mesh="tetra"/>
    </body>
    <site name="object_region" type="box" size="0.15 0.1 0.025" pos="1.3 1.0 0.425" rgba="1 0.85 0 0.25"/>
    <site name="invisible_site" type="sphere" size="0.02" rgba="0 0 0 0"/>
  </worldbody>
</mujoco>
"""


@pytest.fixture(scope="module")
def small():
    model = mujoco.MjModel.from_xml_string(SMALL_XML)
    prims = convert.primitives(model, obstacle_names=["wall"])
    return model, {p.label: p for p in prims}


@pytest.fixture(scope="module")
def push():
    return load_curriculum(REPO / "curricula" / "push.yaml")


def test_colours_are_python_floats_in_0_1_with_alpha_split():
    color, opacity = convert.rgba_to_color(np.array([1, 0, 1, 0.25], dtype=np.float32))
    assert color == (1.0, 0.0, 1.0) and opacity == 0.25
    assert all(type(v) is float for v in (*color, opacity))  # viser reads ints as 0-255
    with pytest.raises(ValueError, match=r"floats in \[0, 1\]"):
        convert.rgba_to_color((255, 0, 255, 255))


def test_half_sizes_become_full_extents():
    assert convert.half_to_full(np.array([0.1, 0.01, 0.05])) == pytest.approx((0.2, 0.02, 0.1))


@pytest.mark.parametrize("yaw", [0.0, 30.0, 90.0, -45.0, 179.0])
def test_matrix_to_wxyz_matches_the_yaw_quaternion(yaw):
    q = np.array(yaw_quat_wxyz(yaw))
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, q)
    wxyz = convert.mat_to_wxyz(mat)
    np.testing.assert_allclose(wxyz, q, atol=1e-12)  # w first, no axis swap
    assert convert.yaw_deg_of(wxyz) == pytest.approx(yaw)


def test_wxyz_has_nonnegative_w_and_is_the_same_rotation():
    q = np.array([-0.5, 0.5, -0.5, 0.5])  # w < 0
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, q)
    wxyz = np.array(convert.mat_to_wxyz(mat))
    assert wxyz[0] >= 0
    np.testing.assert_allclose(wxyz, -q, atol=1e-12)


def test_box_full_extents_pose_and_role(small):
    _, p = small
    wall = p["wall"]
    assert isinstance(wall, convert.Box) and wall.role == convert.ROLE_OBSTACLE
    assert wall.dimensions == pytest.approx((0.2, 0.4, 0.6))
    assert wall.position == pytest.approx((1.0, 2.0, 0.5))
    np.testing.assert_allclose(wall.wxyz, yaw_quat_wxyz(90.0), atol=1e-9)
    assert wall.color == (1.0, 0.0, 1.0) and wall.opacity == 1.0


def test_material_colour_unless_the_geom_sets_its_own(small):
    _, p = small
    assert p["painted"].color == pytest.approx((0.9, 0.1, 0.1))
    assert p["own_colour"].color == pytest.approx((0.0, 1.0, 0.0)) and p["own_colour"].opacity == pytest.approx(0.5)


def test_hidden_groups_and_transparent_elements_are_left_out(small):
    _, p = small
    assert {"hidden_group", "transparent", "invisible_site"}.isdisjoint(p)


def test_round_shapes_become_meshes_of_the_right_size(small):
    _, p = small
    ball, pill, can = p["ball"].mesh, p["pill"].mesh, p["can"].mesh
    np.testing.assert_allclose(np.linalg.norm(ball.vertices, axis=1), 0.07, rtol=1e-9)
    np.testing.assert_allclose(pill.extents, (0.04, 0.04, 0.24), rtol=1e-6)  # 2 r, 2 r, 2 half + 2 r
    np.testing.assert_allclose(can.extents, (0.06, 0.06, 0.10), rtol=1e-2)
    floor = p["ground"]
    assert floor.role == "floor" and floor.mesh.extents[:2] == pytest.approx((4.0, 2.0))


def test_mesh_vertices_in_world_match_mujoco(small):
    model, p = small
    tetra = p["tetra"]
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, np.array(tetra.wxyz))
    world = tetra.mesh.vertices @ rot.reshape(3, 3).T + tetra.position
    # MuJoCo re-centres a mesh on its inertial frame; placed back, it is the body's tetrahedron
    body_rot = data.xmat[model.body("tip").id].reshape(3, 3)
    local = (world - data.xpos[model.body("tip").id]) @ body_rot
    expected = np.array([[0, 0, 0], [0.2, 0, 0], [0, 0.1, 0], [0, 0, 0.3]])
    np.testing.assert_allclose(np.sort(local, axis=0), np.sort(expected, axis=0), atol=1e-6)  # float32 verts


def test_sites_become_region_boxes(small):
    _, p = small
    region = p["object_region"]
    assert isinstance(region, convert.Box) and region.role == convert.ROLE_OBJECT_REGION
    assert region.dimensions == pytest.approx((0.3, 0.2, 0.05)) and region.opacity == pytest.approx(0.25)
    assert region.source[0] == "site"


def test_unknown_obstacle_name_is_an_error():
    model = mujoco.MjModel.from_xml_string(SMALL_XML)
    with pytest.raises(ValueError, match="obstacles not in the compiled model: nowhere"):
        convert.primitives(model, obstacle_names=["nowhere"])


def test_push_stage_3_shows_robot_table_regions_and_obstacles_as_compiled(push):
    model = model_from_root(compile_stage(push, 3))
    stage = push.resolved_stages()[3]
    prims = convert.primitives(model, obstacle_names=[o.name for o in stage.obstacles])
    by_role: dict[str, list] = {}
    for p in prims:
        by_role.setdefault(p.role, []).append(p)
    n_mesh_geoms = sum(int(model.geom_type[g]) == int(mujoco.mjtGeom.mjGEOM_MESH) for g in range(model.ngeom))
    assert sum(isinstance(p, convert.Mesh) for p in by_role["robot"]) == n_mesh_geoms > 10
    (table,) = by_role["table"]
    assert table.dimensions == pytest.approx(push.table.size_m)
    assert table.position[2] + table.dimensions[2] / 2 == pytest.approx(FETCH_WORLD_FROM_TABLE_M[2])  # top at z=0.4
    (obj,) = by_role["object"]
    assert obj.dimensions == pytest.approx((2 * push.object.half_size_m,) * 3)
    (yellow,) = by_role[convert.ROLE_OBJECT_REGION]
    (blue,) = by_role[convert.ROLE_GOAL_REGION]
    assert (*yellow.color, yellow.opacity) == pytest.approx(OBJECT_REGION_RGBA)
    assert (*blue.color, blue.opacity) == pytest.approx(GOAL_REGION_RGBA)
    reg = push.object.region
    assert yellow.dimensions[:2] == pytest.approx((reg.x_m[1] - reg.x_m[0], reg.y_m[1] - reg.y_m[0]))
    infos = convert.obstacle_infos(prims)
    assert [i.name for i in infos] == [o.name for o in stage.obstacles]
    for info, ob in zip(infos, stage.obstacles):
        assert info.size_m == pytest.approx(ob.size_m)
        assert info.center_table_m == pytest.approx(ob.center_m)
        assert info.yaw_deg == pytest.approx(ob.yaw_deg)
    assert all(p.color == (1.0, 0.0, 1.0) for p in by_role["obstacle"])
    assert "obstacle" not in {p.role for p in convert.primitives(model_from_root(compile_stage(push, 0)))}


def test_yawed_obstacle_keeps_yaw_and_full_size(push):
    data = push.model_dump()
    data["stages"] = [{"name": "s", "delta": 0.9, "obstacles": [
        {"name": "slanted", "size_m": [0.12, 0.03, 0.08], "pos_m": [0.05, -0.02], "yaw_deg": 30.0}]}]
    cur = Curriculum.model_validate(data)
    model = model_from_root(compile_stage(cur, 0))
    (info,) = convert.obstacle_infos(convert.primitives(model, obstacle_names=["slanted"]))
    assert info.size_m == pytest.approx((0.12, 0.03, 0.08))
    assert info.center_table_m == pytest.approx((0.05, -0.02, 0.04))
    assert info.yaw_deg == pytest.approx(30.0)
    assert info.describe() == "slanted: 0.120 x 0.030 x 0.080 m at (+0.050, -0.020, +0.040) yaw 30 deg"


def test_moving_parts_are_robot_links_and_the_cube(push):
    model = model_from_root(compile_stage(push, 1))
    prims = convert.primitives(model, obstacle_names=["obstacle0"])
    roles = {p.role for p in convert.moving(model, prims)}
    assert {"robot", "object"} <= roles
    assert roles.isdisjoint({"table", "obstacle", "floor", convert.ROLE_OBJECT_REGION, convert.ROLE_GOAL_REGION})


def test_pose_of_follows_a_new_state(push):
    model = model_from_root(compile_stage(push, 0))
    prims = {p.label: p for p in convert.primitives(model)}
    data = mujoco.MjData(model)
    adr = model.jnt_qposadr[model.joint("object0:joint").id]
    data.qpos[adr : adr + 7] = (1.2, 0.9, 0.425, math.cos(0.25), 0, 0, math.sin(0.25))
    mujoco.mj_forward(model, data)
    pos, wxyz = convert.pose_of(data, prims["object0"].source)
    assert pos == pytest.approx((1.2, 0.9, 0.425))
    assert convert.yaw_deg_of(wxyz) == pytest.approx(math.degrees(0.5))
