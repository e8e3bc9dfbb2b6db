"""The compiler is pure and puts obstacles, regions and Fetch names where the curriculum says."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from coher_kit.curriculum.loader import load_curriculum
from coher_kit.frames import FETCH_WORLD_FROM_TABLE_M
from coher_kit.sim.compiler import CompileError, compile_stage
from coher_kit.sim.export import load_scene, model_from_root, scene_xml, write_scenes

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def push():
    return load_curriculum(REPO / "curricula" / "push.yaml")


def test_fetch_names_and_obstacles(push):
    stage = push.resolved_stages()[3]
    m = model_from_root(compile_stage(push, 3))
    for name in ("robot0:grip", "object0", "target0", "object_region", "goal_region"):
        assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, name) >= 0, name
    assert m.body("table0").id > 0 and m.body("robot0:mocap").mocapid[0] == 0
    assert int(m.jnt_type[m.joint("object0:joint").id]) == int(mujoco.mjtJoint.mjJNT_FREE)
    for ob in stage.obstacles:
        g = m.geom(ob.name)
        np.testing.assert_allclose(g.size, np.array(ob.size_m) / 2)
        np.testing.assert_allclose(m.body(ob.name).pos, np.add(ob.center_m, FETCH_WORLD_FROM_TABLE_M))
        np.testing.assert_allclose(g.rgba, (1, 0, 1, 1))
        assert m.body(ob.name).jntnum[0] == 0  # static
    # regions are visual only: sites, never geoms
    assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "object_region") == -1
    reg = push.object.region
    np.testing.assert_allclose(
        m.site("object_region").pos[:2], np.add([np.mean(reg.x_m), np.mean(reg.y_m)], FETCH_WORLD_FROM_TABLE_M[:2])
    )


def test_compile_is_pure_and_stable(push):
    a = scene_xml(compile_stage(push, 2), "assets")
    b = scene_xml(compile_stage(push, 2), "assets")
    assert a == b
    assert b"//unnamed" not in a
    assert scene_xml(compile_stage(push, 1), "assets") != a


def test_yawed_obstacle_and_table_size(push):
    stages = [{"name": "s0", "delta": 0.9, "obstacles": [
        {"name": "w", "size_m": [0.2, 0.02, 0.1], "pos_m": [0.0, 0.1], "yaw_deg": 90.0}]}]
    cur = push.model_copy(update={"stages": push.model_validate({**push.model_dump(), "stages": stages}).stages,
                                  "table": push.table.model_copy(update={"size_m": (0.6, 0.8, 0.3)})})
    m = model_from_root(compile_stage(cur, 0))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    xmat = d.geom_xmat[m.geom("w").id].reshape(3, 3)
    np.testing.assert_allclose(xmat[:, 0], [0, 1, 0], atol=1e-7)  # box x axis now along world y
    table = m.geom(m.body("table0").geomadr[0])
    np.testing.assert_allclose(table.size, [0.3, 0.4, 0.15])
    assert d.geom_xpos[table.id][2] + table.size[2] == pytest.approx(FETCH_WORLD_FROM_TABLE_M[2])


def test_contact_settings_reach_the_model(push):
    # push.yaml, as the authors' XMLs: the cube has condim 3 on the open table (default_push_env.xml)
    # and 6 from stage 2 on (push1/2/3.xml), where every obstacle has condim 6 too
    cube = [int(model_from_root(compile_stage(push, i)).geom("object0").condim[0]) for i in range(4)]
    assert cube == [3, 6, 6, 6]
    m = model_from_root(compile_stage(push, 1))
    assert int(m.geom("obstacle0").condim[0]) == 6
    data = push.model_dump()
    data["object"].update(condim=None)
    data["stages"][1].update(object=None)
    data["stages"][1]["add"][0].update(condim=None)
    # omitted: the Fetch cube and MuJoCo's default box keep condim 3 and MuJoCo's default friction
    m = model_from_root(compile_stage(type(push).model_validate(data), 1))
    for name in ("object0", "obstacle0"):
        assert int(m.geom(name).condim[0]) == 3
        np.testing.assert_allclose(m.geom(name).friction, [1.0, 0.005, 0.0001])
    data["object"].update(condim=1, friction=(0.8, 0.01, 0.0002))
    data["stages"][1]["add"][0].update(condim=4)
    m = model_from_root(compile_stage(type(push).model_validate(data), 1))
    assert int(m.geom("object0").condim[0]) == 1
    np.testing.assert_allclose(m.geom("object0").friction, [0.8, 0.01, 0.0002])
    assert int(m.geom("obstacle0").condim[0]) == 4
    np.testing.assert_allclose(m.geom("obstacle0").friction, [1.0, 0.005, 0.0001])


def test_stage_object_changes_carry_to_later_stages(push):
    data = push.model_dump()
    data["object"].update(condim=3, friction=(0.8, 0.01, 0.0002))
    data["stages"][1].update(object={"condim": 6})
    data["stages"][3].update(object={"condim": 4, "friction": (1.2, 0.02, 0.0003)})
    cur = type(push).model_validate(data)
    got = []
    for i in range(4):
        g = model_from_root(compile_stage(cur, i)).geom("object0")
        got.append((int(g.condim[0]), tuple(np.round(g.friction, 6))))
    assert got == [(3, (0.8, 0.01, 0.0002)), (6, (0.8, 0.01, 0.0002)), (6, (0.8, 0.01, 0.0002)),
                   (4, (1.2, 0.02, 0.0003))]


def test_stage_out_of_range(push):
    with pytest.raises(CompileError, match=r"no stage '4' in curriculum 'push' \(stages: 0 open_table, 1 far_wall, 2 ten_cm_gap, 3 middle_block\)"):
        compile_stage(push, 4)


def test_reserved_name_is_refused(push):
    data = push.model_dump()
    data["stages"] = [{"name": "s0", "delta": 0.9, "obstacles": [{"name": "table0", "size_m": [0.1, 0.1, 0.1], "pos_m": [0, 0]}]}]
    cur = type(push).model_validate(data)
    with pytest.raises(CompileError, match="obstacle name 'table0' is used by the Fetch scene"):
        compile_stage(cur, 0)


def test_an_obstacle_named_like_a_robot_part_is_refused(push):
    data = push.model_dump()
    data["stages"] = [{"name": "s0", "delta": 0.9, "obstacles": [{"name": "panda0_box", "size_m": [0.1, 0.1, 0.1], "pos_m": [0, 0]}]}]
    with pytest.raises(CompileError, match=r"^stage 0 's0': obstacle name 'panda0_box' starts with 'panda0_', which "
                                           r"names the robot's parts; pick another$"):
        compile_stage(type(push).model_validate(data), 0)


@pytest.mark.parametrize("task", ["push", "pick_and_place", "reach"])
def test_the_reserved_names_are_those_of_the_parsed_scene(task):
    # validate reads them with lxml (no MuJoCo import); they must be what dm_control.mjcf sees
    from dm_control import mjcf

    from coher_kit.sim import fetch_assets

    root = mjcf.from_xml_string(fetch_assets.inlined_xml(task), model_dir=str(fetch_assets.fetch_dir()))
    parsed = {el.name for el in root.find_all("body") + root.find_all("geom") + root.find_all("site") if el.name}
    assert fetch_assets.scene_names(task) == parsed and {"table0", "robot0:grip"} <= parsed


def test_scene_of_an_edited_curriculum_is_refused(push, tmp_path):
    (path,) = write_scenes(push, tmp_path, [1])
    assert load_scene(path, push, 1).nbody > 0
    edited = push.model_copy(update={"distance_threshold_m": 0.04})
    with pytest.raises(CompileError, match="compiled from a different version of curriculum 'push'"):
        load_scene(path, edited, 1)
    with pytest.raises(CompileError, match="recompile it with: coher-kit compile"):
        load_scene(path, push, 2)
