"""StageEnv.set_difficulty: the obstacles scaled in the compiled model in place, the samplers with them."""

from pathlib import Path

import mujoco
import numpy as np
import pytest

from coher_kit.frames import table_to_fetch_world
from coher_kit.sim.env import StageEnv

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def push():
    env = StageEnv(ROOT / "curricula/push.yaml", stage=3)
    yield env
    env.close()


def _geom(env, name):
    return mujoco.mj_name2id(env.model, mujoco.mjtObj.mjOBJ_GEOM, name)


def _contact_with(env, name):
    g, cube = _geom(env, name), _geom(env, "object0")
    d = env.data
    return any({int(d.contact[i].geom1), int(d.contact[i].geom2)} == {g, cube} for i in range(d.ncon))


def _cube_at(env, xy_table):
    """Put the resting cube at a table-frame (x, y) without the sampler's check; forward only."""
    m, d = env.model, env.data
    adr = m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "object0:joint")]
    d.qpos[adr:adr + 3] = table_to_fetch_world((*xy_table, 0.025))
    mujoco.mj_forward(m, d)


def test_low_walls_shorten_about_their_centre_and_collide_only_where_they_are(push):
    full = push.model.geom_size[_geom(push, "obstacle2")].copy()
    push.set_difficulty(0.5)
    push.reset(seed=0)
    g = _geom(push, "obstacle2")
    assert push.model.geom_size[g] == pytest.approx([0.05, 0.01, 0.05])  # half of the 0.2 m length
    assert push.data.geom_xpos[g] == pytest.approx(table_to_fetch_world((0.0, -0.1, 0.05)))
    _cube_at(push, (0.03, -0.1))  # inside the shortened wall
    assert _contact_with(push, "obstacle2")
    _cube_at(push, (0.09, -0.1))  # inside the full wall only
    assert not _contact_with(push, "obstacle2")
    # the samplers know: a cube there is accepted at s = 0.5 and refused at s = 1
    push.reset(seed=0, options={"object_pos": table_to_fetch_world((0.09, -0.1, 0.025))[:2]})
    push.set_difficulty(1.0)
    with pytest.raises(ValueError, match="touches an obstacle"):
        push.reset(seed=0, options={"object_pos": table_to_fetch_world((0.09, -0.1, 0.025))[:2]})
    assert push.model.geom_size[g] == pytest.approx(full)


def test_at_zero_the_obstacles_are_gone_and_back_at_one(push):
    push.set_difficulty(0.0)
    push.reset(seed=0, options={"object_pos": table_to_fetch_world((0.0, -0.1, 0.025))[:2]})  # the wall's centre
    assert not _contact_with(push, "obstacle2")
    assert push.model.geom_rgba[_geom(push, "obstacle2"), 3] == 0.0
    push.set_difficulty(1.0)
    fresh = StageEnv(ROOT / "curricula/push.yaml", stage=3)
    try:
        for name in ("obstacle0", "obstacle1", "obstacle2"):
            g = _geom(push, name)
            for field in ("geom_size", "geom_rgba", "geom_contype", "geom_conaffinity"):
                assert np.array_equal(getattr(push.model, field)[g], getattr(fresh.model, field)[g]), (name, field)
            b = push.model.geom_bodyid[g]
            assert np.array_equal(push.model.body_pos[b], fresh.model.body_pos[b])
    finally:
        fresh.close()


def test_tall_walls_shrink_in_height_and_stay_on_the_table():
    env = StageEnv(ROOT / "curricula/pick_and_place.yaml", stage=3)
    try:
        env.set_difficulty(0.25)
        env.reset(seed=0)
        g = _geom(env, "obstacle2")  # 0.9 m tall
        assert env.model.geom_size[g] == pytest.approx([0.1, 0.01, 0.1125])
        assert env.data.geom_xpos[g][2] == pytest.approx(0.4 + 0.1125)  # bottom on the table top (z 0.4)
        assert env.difficulty == 0.25
        with pytest.raises(ValueError, match=r"difficulty must be in \[0, 1\]"):
            env.set_difficulty(1.5)
        with pytest.raises(RuntimeError, match="call reset"):
            env.set_difficulty(0.5)
            env.step(np.zeros(4))
    finally:
        env.close()
