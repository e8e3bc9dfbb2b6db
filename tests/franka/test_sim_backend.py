"""The adapter drives the simulated Fetch env through full episodes (sim-to-real chain without a robot)."""

from __future__ import annotations

import numpy as np
import pytest

from coher_kit.franka._io import select_stage
from coher_kit.franka.adapter import CommandAdapter, Workspace
from coher_kit.franka.backends import EnvBackend
from coher_kit.franka.layout import build_layout
from coher_kit.franka.mounting import DEFAULT_MOUNTING, Mounting
from coher_kit.sim.env import StageEnv

from coher_kit.train.demos import ScriptedPickAndPlace
from tests.franka.conftest import PICK_AND_PLACE


@pytest.fixture(scope="module")
def env():
    e = StageEnv(PICK_AND_PLACE, stage=0)  # the open table: the scripted pick has no wall to avoid
    yield e
    e.close()


@pytest.mark.parametrize("mount", [DEFAULT_MOUNTING, Mounting(-0.45, 0.08, -0.02, 25.0)])
def test_adapter_drives_full_episodes(env, pick_and_place, mount):
    doc = build_layout(pick_and_place, select_stage(pick_and_place, 0), mount, "p", "0" * 64)
    adapter = CommandAdapter.from_layout(doc)
    backend = EnvBackend(env, adapter)
    for seed in range(3):
        backend.reset(seed=seed)
        policy = ScriptedPickAndPlace()
        steps, changes = 0, []
        while not backend.truncated:
            action = policy(backend.obs)
            cmd = adapter.step(backend, action)
            steps += 1
            changes += [cmd.gripper] if cmd.gripper_changed else []
            if not cmd.clamped:
                # The env received the policy's own action: the frames chain back without loss.
                np.testing.assert_allclose(backend.last_action[:3], np.clip(action[:3], -1, 1), atol=1e-5)
        assert steps == pick_and_place.episode_steps
        assert changes == ["clamp"]  # grasped once, never let go
        assert backend.info["is_success"] == 1.0, seed
        # The cube sits at the goal, expressed in the base frame too.
        cube_base = adapter.policy_to_base(backend.obs["achieved_goal"])
        goal_base = adapter.policy_to_base(backend.obs["desired_goal"])
        assert np.linalg.norm(cube_base - goal_base) < pick_and_place.distance_threshold_m


def test_workspace_clamp_holds_the_simulated_gripper(env, pick_and_place):
    doc = build_layout(pick_and_place, select_stage(pick_and_place, 0), DEFAULT_MOUNTING, "p", "0" * 64)
    ws = Workspace.over_table(doc, z_max_m=0.25)
    adapter = CommandAdapter(ws, doc.table_mounting())
    backend = EnvBackend(env, adapter)
    backend.reset(seed=0)
    heights, clamped = [], []
    for _ in range(40):  # a policy that only ever wants up
        clamped.append(adapter.step(backend, [0, 0, 1, 1]).clamped)
        heights.append(backend.gripper_position_m()[2])
    assert max(heights) < 0.25 + 0.005  # the mocap weld follows within millimetres
    assert max(heights) > 0.24  # and it did go up to the limit
    assert clamped[-1] and not clamped[0]


def test_as_built_scene_runs_in_simulation(stage4_export, tmp_path):
    """A measured layout comes back as a curriculum the env compiles, with the measured obstacle."""
    import json

    import mujoco

    from coher_kit.frames import table_to_fetch_world
    from coher_kit.franka.export import import_franka
    from coher_kit.franka.layout import read_layout

    _, out = stage4_export
    doc = json.loads((out / "layout.json").read_text())
    wall = next(it for it in doc["items"] if it["name"] == "obstacle2")
    wall["center_m"], wall["size_m"] = [0.53, -0.10, 0.445], [0.2, 0.02, 0.89]  # as measured
    (tmp_path / "layout.json").write_text(json.dumps(doc))
    path, _ = import_franka(tmp_path / "layout.json")
    env = StageEnv(path, stage=0)
    try:
        gid = mujoco.mj_name2id(env.model, mujoco.mjtObj.mjOBJ_GEOM, "obstacle2")
        np.testing.assert_allclose(env.data.geom_xpos[gid], table_to_fetch_world((0.13, -0.10, 0.445)), atol=1e-9)
        np.testing.assert_allclose(env.model.geom_size[gid] * 2, (0.2, 0.02, 0.89), atol=1e-9)
        adapter = CommandAdapter.from_layout(read_layout(tmp_path / "layout.json"))
        backend = EnvBackend(env, adapter)
        backend.reset(seed=0)
        rng = np.random.default_rng(0)
        steps = 0
        while not backend.truncated:
            adapter.step(backend, rng.uniform(-1, 1, 4))
            steps += 1
        assert steps == env.max_episode_steps
    finally:
        env.close()
