"""`robot: panda`: the compiled scenes in the Panda base frame, clean long rollouts, a scripted grasp
that solves the open table, and the Fetch layout of observation and action."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from coher_kit.curriculum.checks import check_curriculum
from coher_kit.curriculum.loader import check_file, load_curriculum
from coher_kit.sim import panda_assets
from coher_kit.sim.compiler import compile_stage
from coher_kit.sim.env import StageEnv
from coher_kit.sim.export import model_from_root, scene_xml
from coher_kit.train.demos import ScriptedPickAndPlace

REPO = Path(__file__).resolve().parents[2]
PICK = REPO / "curricula" / "panda_pick_and_place.yaml"
PUSH = REPO / "curricula" / "panda_push.yaml"
# The paper's stage-4 walls in the Franka base frame (paper-facts): name -> (centre, FULL size).
PAPER_WALLS = {
    "obstacle0": ((0.55, 0.05, 0.25), (0.20, 0.02, 0.50)),
    "obstacle1": ((0.30, 0.05, 0.15), (0.30, 0.02, 0.30)),
    "obstacle2": ((0.55, -0.10, 0.45), (0.20, 0.02, 0.90)),
}
PAPER_GRIPPER_START = (0.40, 0.25, 0.16)  # the authors' mocap start, Franka base frame


@pytest.fixture(scope="module")
def pick_env():
    return StageEnv(PICK)


def test_stage4_walls_and_start_are_the_papers_in_the_base_frame(pick_env):
    cur = load_curriculum(PICK)
    assert cur.robot == "panda" and [s.delta for s in cur.stages] == [0.7] * 4
    m = model_from_root(compile_stage(cur, 3))
    assert m.body("panda0_link0").pos.tolist() == [0.0, 0.0, 0.0]
    for name, (centre, size) in PAPER_WALLS.items():
        np.testing.assert_allclose(m.body(name).pos, centre, atol=1e-12)
        np.testing.assert_allclose(2 * m.geom(name).size, size, atol=1e-12)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    table = int(m.body_geomadr[m.body("table0").id])
    assert d.geom_xpos[table][2] + m.geom_size[table][2] == pytest.approx(0.0)  # top on the base plane
    np.testing.assert_allclose(d.geom_xpos[table][:2], (0.40, 0.0))  # centre 0.40 m in front of the base
    pick_env.set_stage(3)
    assert pick_env.data.mocap_pos[0].tolist() == pytest.approx(PAPER_GRIPPER_START)
    # after the set-up steps the grip site is where the mocap was sent (gravity compensated arm)
    np.testing.assert_allclose(pick_env.initial_gripper_xpos, PAPER_GRIPPER_START, atol=0.002)


def test_scene_says_where_the_robot_comes_from():
    xml = scene_xml(compile_stage(load_curriculum(PICK), 0), "../../assets").decode()
    head = xml.splitlines()[1]
    assert head.startswith("  <!-- Franka Panda from gymnasium-robotics 1.4.2") and "Apache License 2.0" in head


def test_scene_names_without_meshes_match_the_built_scene():
    for task in ("pick_and_place", "reach"):
        root = panda_assets.panda_root(task)
        built = {el.name for tag in ("body", "geom", "site") for el in root.find_all(tag) if el.name}
        assert panda_assets.scene_names(task) == frozenset(built)


def test_fetch_layout_of_spaces_and_reward(pick_env):
    pick_env.set_stage(0)
    obs, _ = pick_env.reset(seed=3)
    assert pick_env.action_space.shape == (4,) and obs["observation"].shape == (25,)
    np.testing.assert_array_equal(obs["achieved_goal"], obs["observation"][3:6])
    np.testing.assert_allclose(obs["observation"][6:9], obs["observation"][3:6] - obs["observation"][0:3])
    a, g = np.zeros((5, 3)), np.zeros((5, 3))
    g[:, 0] = [0.0, 0.049, 0.051, 0.2, 1.0]
    assert pick_env.compute_reward(a, g, None).tolist() == [0.0, 0.0, -1.0, -1.0, -1.0]


def test_env_checker_passes():
    check_env(StageEnv(PICK, stage=3), skip_render_check=True)
    check_env(StageEnv(PUSH, stage=1), skip_render_check=True)


def _arm_and_finger_joints(m):
    names = [*panda_assets.ARM_JOINTS, *panda_assets.FINGER_JOINTS]
    ids = [m.joint(n).id for n in names]
    return m.jnt_qposadr[ids], m.jnt_range[ids]


def _warnings(d) -> dict[str, int]:
    return {mujoco.mjtWarning(i).name: int(d.warning[i].number) for i in range(len(d.warning)) if d.warning[i].number}


@pytest.mark.parametrize("path", [PICK, PUSH], ids=["pick_and_place", "push"])
def test_long_random_rollouts_are_clean_and_keep_the_joint_limits(path):
    env = StageEnv(path)
    rng = np.random.default_rng(7)
    worst_arm = worst_finger = 0.0
    for stage in range(env.num_stages):
        env.set_stage(stage)
        adr, (lo, hi) = _arm_and_finger_joints(env.model)[0], _arm_and_finger_joints(env.model)[1].T
        for ep in range(3):
            env.reset(seed=ep)
            for _ in range(100):
                env.step(rng.uniform(-1, 1, 4).astype(np.float32))
                over = np.maximum(lo - env.data.qpos[adr], env.data.qpos[adr] - hi)
                worst_arm, worst_finger = max(worst_arm, over[:7].max()), max(worst_finger, over[7:].max())
            assert not _warnings(env.data), f"stage {stage} episode {ep}: MuJoCo warnings {_warnings(env.data)}"
            assert np.all(np.isfinite(env.data.qpos))
    # limits are constraints (soft, as in every MuJoCo model): measured 0.0033 rad and 0.9 mm at most
    assert worst_arm < 0.01, f"an arm joint went {worst_arm:.4f} rad past its limit"
    assert worst_finger < 0.002, f"a finger went {worst_finger * 1000:.2f} mm past its limit"


def test_scripted_grasp_solves_the_open_table_and_holds_the_2kg_cube(pick_env):
    assert pick_env.curriculum.object.mass_kg == 2.0
    pick_env.set_stage(0)
    solved = lifted = 0
    for seed in range(20):
        obs, _ = pick_env.reset(seed=seed)
        in_air = obs["desired_goal"][2] > pick_env._sim.height_offset + 0.05
        policy = ScriptedPickAndPlace()
        for _ in range(pick_env.max_episode_steps):
            obs, _, _, _, info = pick_env.step(policy.act(obs))
        solved += int(info["is_success"])
        lifted += int(info["is_success"] and in_air)
    assert solved >= 16, f"the scripted grasp solved {solved} of 20 episodes"
    assert lifted >= 5, f"only {lifted} goals in the air were reached"  # seeds 0-19 draw 8 of them


def test_validate_knows_the_panda_workspace(tmp_path):
    src = PICK.read_text()
    # a table that reaches under the robot, a box on the base, and a goal area beyond the reach
    bad = src.replace("size_m: [0.5, 0.7, 0.4]", "size_m: [1.6, 0.7, 0.4]").replace(
        "  - name: high_wall           # 0.5 m tall, beyond the cube area\n    delta: 0.7\n    add:\n",
        "  - name: high_wall           # 0.5 m tall, beyond the cube area\n    delta: 0.7\n    add:\n"
        "      - {name: on_base, size_m: [0.1, 0.1, 0.1], pos_m: [-0.35, 0.0]}\n",
    ).replace("region: {x_m: [-0.20, 0.20], y_m: [-0.35, -0.15]}", "region: {x_m: [-0.20, 0.75], y_m: [-0.35, -0.15]}")
    f = tmp_path / "bad.yaml"
    f.write_text(bad)
    _, problems = check_file(f)
    messages = [(p.path, p.message, p.severity) for p in problems]
    assert ("stages[1].add[0]", "'on_base' stands within 0.15 m of the Panda base axis, where the arm itself stands",
            "error") in messages
    assert any(p == "goal.region" and "from the Panda shoulder, beyond its 0.855 m reach" in m for p, m, _ in messages)
    assert not [m for m in messages if m[2] == "error" and m[0] != "stages[1].add[0]"]
    # the shipped Panda curricula are inside the reach and clear of the base
    for path in (PICK, PUSH):
        assert not [p for p in check_curriculum(load_curriculum(path)) if "Panda" in p[1]]


def test_preview_draws_the_panda_and_lists_obstacles_in_the_table_frame(pick_env):
    from coher_kit.preview import stages

    scene = stages.build_stage(pick_env, 3)
    links = {p.label for p in scene.prims if p.role == "robot"}
    assert {"panda0_link0", "panda0_link7"} <= {pick_env.model.body(int(pick_env.model.geom_bodyid[p.source[1]])).name
                                               for p in scene.prims if p.role == "robot" and p.source[0] == "geom"}
    assert len(links) >= 10
    listed = {o.name: o.center_table_m for o in scene.obstacles}
    assert listed == {"obstacle0": (0.15, 0.05, 0.25), "obstacle1": (-0.1, 0.05, 0.15), "obstacle2": (0.15, -0.1, 0.45)}


def test_export_franka_takes_the_mounting_from_a_panda_curriculum(tmp_path, monkeypatch):
    from coher_kit.franka import export
    from coher_kit.franka.export import export_franka
    from coher_kit.franka.mounting import Mounting

    doc = export_franka(PICK, 3, tmp_path / "own").layout
    assert (doc.mounting.x_m, doc.mounting.y_m, doc.mounting.z_m, doc.mounting.yaw_deg) == (-0.4, 0.0, 0.0, 0.0)
    walls = {it.name: tuple(it.center_m) for it in doc.items if it.kind == "obstacle"}
    assert walls == {name: c for name, (c, _) in PAPER_WALLS.items()}
    assert not [w for w in doc.warnings if "--mount" in w]
    # the adapter maps the real base frame onto the Panda policy's frame: the same frame, here
    from coher_kit.franka.adapter import CommandAdapter

    adapter = CommandAdapter.from_layout(doc)
    np.testing.assert_allclose(adapter.base_to_policy((0.55, -0.10, 0.45)), (0.55, -0.10, 0.45), atol=1e-12)
    np.testing.assert_allclose(adapter.policy_to_base(PAPER_GRIPPER_START), PAPER_GRIPPER_START, atol=1e-12)
    monkeypatch.setattr(export, "_parts", lambda: ())  # the layout only: the files were checked above
    other = export_franka(PICK, 3, tmp_path / "other", Mounting(-0.5, 0.0, 0.0, 0.0)).layout
    assert [w for w in other.warnings if w.startswith("--mount x=-0.5,y=0,z=0,yaw=0 differs from the mounting "
                                                      "panda_pick_and_place was simulated")]
