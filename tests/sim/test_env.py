"""The goal env: gymnasium API, sampling clear of obstacles, stage switching, reset options."""

from __future__ import annotations

import math
import re
from pathlib import Path

import gymnasium
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from coher_kit.curriculum.loader import load_curriculum
from coher_kit.curriculum.models import Curriculum
from coher_kit.curriculum.problems import CurriculumError
from coher_kit.sim import ENV_ID
from coher_kit.sim.compiler import CompileError
from coher_kit.sim.env import StageEnv
from coher_kit.sim.export import write_scenes
from coher_kit.sim.sampling import SamplingError

REPO = Path(__file__).resolve().parents[2]
PUSH = REPO / "curricula" / "push.yaml"
REACH = REPO / "curricula" / "reach_wall.yaml"


@pytest.fixture(scope="module")
def push_env():
    env = StageEnv(PUSH, stage=3)
    yield env
    env.close()


@pytest.mark.filterwarnings("ignore:.*infinity")
def test_check_env_push_and_reach():
    check_env(StageEnv(PUSH, stage=2), skip_render_check=True)
    check_env(StageEnv(REACH, stage=1), skip_render_check=True)


@pytest.mark.filterwarnings("ignore:.*infinity", "ignore:.*spec")
def test_check_env_pick_and_place_renders_headless():
    env = StageEnv(REPO / "curricula" / "pick_and_place.yaml", stage=3, render_mode="rgb_array", width=96, height=64)
    check_env(env)
    env.reset(seed=0)
    img = env.render()
    assert img.shape == (64, 96, 3) and img.dtype == np.uint8 and img.std() > 0
    env.close()


def test_observation_layout_and_reward(push_env):
    obs, _ = push_env.reset(seed=3)
    o = obs["observation"]
    assert o.shape == (25,)
    np.testing.assert_allclose(o[3:6], obs["achieved_goal"])
    np.testing.assert_allclose(o[6:9], o[3:6] - o[0:3])
    obs, reward, terminated, truncated, info = push_env.step(np.zeros(4, dtype=np.float32))
    d = np.linalg.norm(obs["achieved_goal"] - obs["desired_goal"])
    assert reward == -float(d > 0.05) and info["is_success"] == float(d < 0.05)
    assert terminated is False and truncated is False


def test_compute_reward_is_vectorised(push_env):
    rng = np.random.default_rng(0)
    a = rng.uniform(0, 0.1, (7, 5, 3))
    b = a + rng.normal(0, 0.04, (7, 5, 3))
    r = push_env.compute_reward(a, b, [{}] * 35)
    assert r.shape == (7, 5) and r.dtype == np.float32
    np.testing.assert_array_equal(r, -(np.linalg.norm(a - b, axis=-1) > 0.05).astype(float))
    assert 0 < (r == 0).sum() < r.size
    with pytest.raises(ValueError, match="shape"):
        push_env.compute_reward(a[0], b, {})


def test_a_goal_exactly_the_threshold_away_is_not_penalised_and_nothing_terminates(push_env):
    """gymnasium-robotics' Fetch: reward -(d > threshold), so a distance equal to the threshold gives
    0.0 (success still needs d < threshold); a goal env of this kind never terminates."""
    goal = np.zeros(3)
    at = np.array([push_env.unwrapped.distance_threshold, 0.0, 0.0])  # the norm is exactly the threshold
    assert push_env.unwrapped.compute_reward(at, goal, {}) == 0.0
    assert push_env.unwrapped.compute_reward(at * 1.0001, goal, {}) == -1.0
    assert push_env.unwrapped.compute_terminated(goal, goal, {}) is False
    assert push_env.unwrapped.compute_truncated(goal, goal, {}) is False


def test_truncates_after_episode_steps():
    env = StageEnv(REACH, stage=0)
    env.reset(seed=0)
    flags = [env.step(env.action_space.sample())[3] for _ in range(env.curriculum.episode_steps)]
    assert flags == [False] * (len(flags) - 1) + [True]
    assert env.observation_space["observation"].shape == (10,)  # Fetch reach layout


def _contacts(model, data, name):
    """Names of the geoms touching geom `name` (MuJoCo's own collision detection)."""
    gid = model.geom(name).id
    out = set()
    for c in data.contact[: data.ncon]:
        if gid in (c.geom1, c.geom2) and c.dist < 0.001:
            other = c.geom2 if c.geom1 == gid else c.geom1
            out.add(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, other))
    return out


def test_samples_stay_in_regions_and_clear_of_obstacles():
    data = load_curriculum(PUSH).model_dump()
    # a wall across the middle of both regions, so rejection actually happens
    data["stages"] = [{"name": "s", "delta": 0.9, "obstacles": [
        {"name": "wall_a", "size_m": [0.06, 0.3, 0.1], "pos_m": [0.0, 0.25]},
        {"name": "wall_b", "size_m": [0.3, 0.04, 0.1], "pos_m": [0.0, -0.25], "yaw_deg": 30.0}]}]
    cur = Curriculum.model_validate(data)
    env = StageEnv(cur)
    m, d = env.model, env.data
    off = np.array([1.30, 0.75])
    for seed in range(60):
        obs, _ = env.reset(seed=seed)
        obj, goal = obs["achieved_goal"], obs["desired_goal"]
        for p, reg in ((obj, cur.object.region), (goal, cur.goal.region)):
            assert reg.x_m[0] <= p[0] - off[0] <= reg.x_m[1] and reg.y_m[0] <= p[1] - off[1] <= reg.y_m[1]
        mujoco.mj_forward(m, d)
        assert not _contacts(m, d, "object0") & {"wall_a", "wall_b"}
        # the goal, checked by putting the cube there
        adr = m.jnt_qposadr[m.joint("object0:joint").id]
        d.qpos[adr : adr + 3] = goal
        mujoco.mj_forward(m, d)
        assert not _contacts(m, d, "object0") & {"wall_a", "wall_b"}


def test_same_seed_same_episode(push_env):
    runs = []
    for _ in range(2):
        obs, _ = push_env.reset(seed=11)
        rng = np.random.default_rng(5)
        seq = [obs["observation"]]
        for _ in range(5):
            seq.append(push_env.step(rng.uniform(-1, 1, 4))[0]["observation"])
        runs.append(np.array(seq))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_set_stage_switches_in_place(push_env):
    env = push_env
    seen = []
    for i in (0, 3, 1):
        env.set_stage(i)
        with pytest.raises(RuntimeError, match="call reset"):
            env.step(np.zeros(4))
        env.reset(seed=0)
        env.step(np.zeros(4))
        seen.append((env.stage, env.num_stages, sorted(n for n in ("obstacle0", "obstacle1", "obstacle2")
                     if mujoco.mj_name2id(env.model, mujoco.mjtObj.mjOBJ_GEOM, n) >= 0)))
    assert seen == [(0, 4, []), (3, 4, ["obstacle0", "obstacle1", "obstacle2"]), (1, 4, ["obstacle0"])]
    env.set_stage(3)


def test_reset_options_replay_a_task(push_env):
    obj = [1.22, 1.02]
    goal = [1.40, 0.55, 0.43]
    obs, _ = push_env.reset(seed=0, options={"object_pos": obj, "goal": goal})
    np.testing.assert_allclose(obs["achieved_goal"][:2], obj)
    np.testing.assert_allclose(obs["desired_goal"], goal)
    obs3, _ = push_env.reset(options={"object_pos": [1.22, 1.02, 0.45]})
    assert obs3["achieved_goal"][2] == pytest.approx(0.45)


FRAME = "(Fetch world frame, metres)"


@pytest.mark.parametrize(
    "options, message",
    [
        ({"goal_pos": [1, 1, 1]}, "reset options must be a dict with keys object_pos, goal, grasped; got ['goal_pos']"),
        ([1, 2, 3], "reset options must be a dict with keys object_pos, goal, grasped; got list"),
        ({"goal": [1.0, 0.5]}, f"reset option 'goal' must be 3 finite numbers {FRAME}; got [1.0, 0.5]"),
        ({"goal": ["a", "b", "c"]}, f"reset option 'goal' must be 3 finite numbers {FRAME}; got ['a', 'b', 'c']"),
        ({"goal": [1.0, np.nan, 0.4]}, f"reset option 'goal' must be 3 finite numbers {FRAME}; got [1.0, nan, 0.4]"),
        ({"object_pos": "left"}, f"reset option 'object_pos' must be 2 or 3 finite numbers {FRAME}; got 'left'"),
        ({"object_pos": [[1.3, 0.85]]},
         f"reset option 'object_pos' must be 2 or 3 finite numbers {FRAME}; got [[1.3, 0.85]]"),
        ({"object_pos": [1.45, 0.85]}, "reset option 'object_pos' = [1.45, 0.85] touches an obstacle of stage 3 'middle_block'"),
        ({"goal": [1.30, 0.65, 0.425]},
         "reset option 'goal' = [1.3, 0.65, 0.425] touches an obstacle of stage 3 'middle_block'"),
        ({"grasped": True}, "reset option 'grasped' needs task 'pick_and_place' (the fingers of 'push' are blocked); got True"),
        ({"grasped": np.True_},
         "reset option 'grasped' needs task 'pick_and_place' (the fingers of 'push' are blocked); got True"),
        ({"grasped": 1}, "reset option 'grasped' must be true or false; got 1"),
        ({"grasped": "yes"}, "reset option 'grasped' must be true or false; got 'yes'"),
    ],
)
def test_malformed_reset_options(push_env, options, message):
    """Each refusal's whole message, values included."""
    with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
        push_env.reset(options=options)


def test_reach_has_no_object_option():
    with pytest.raises(ValueError, match="task 'reach' has no cube"):
        StageEnv(REACH).reset(options={"object_pos": [1.3, 0.8]})


def test_stage_out_of_range():
    with pytest.raises(CompileError, match=r"no stage '4' in curriculum 'push' \(stages: 0 open_table, 1 far_wall, "):
        StageEnv(PUSH, stage=4)
    env = StageEnv(REACH)
    with pytest.raises(CompileError, match=r"no stage '-1' in curriculum 'reach_wall' \(stages: 0 open, 1 wall\)"):
        env.set_stage(-1)
    assert env.stage == 0


def test_fully_blocked_region_is_a_clear_error():
    # The loader refuses it with file:line ...
    with pytest.raises(CurriculumError, match="blocked_object_region.yaml"):
        StageEnv(REPO / "tests" / "sim" / "bad" / "blocked_object_region.yaml")
    # ... and a curriculum built in Python (no loader checks) fails when the env is built.
    import yaml

    data = yaml.safe_load((REPO / "tests" / "sim" / "bad" / "blocked_object_region.yaml").read_text())
    cur = Curriculum.model_validate(data)
    with pytest.raises(SamplingError, match=r"stage 1 'blocked': could not place the object in object.region "
                       r"x=\[-0.05, 0.05\] y=\[0.15, 0.25\] \(table frame\) clear of the obstacles \(slab\)"):
        StageEnv(cur)


def test_scenes_of_an_edited_curriculum_are_refused(tmp_path):
    cur = load_curriculum(REACH)
    write_scenes(cur, tmp_path)
    env = StageEnv(cur, stage=1, scenes_dir=tmp_path)
    assert env.num_stages == 2
    edited = cur.model_copy(update={"episode_steps": 60})
    with pytest.raises(CompileError, match="compiled from a different version of curriculum 'reach_wall'"):
        StageEnv(edited, scenes_dir=tmp_path)


def test_gymnasium_make():
    env = gymnasium.make(ENV_ID, curriculum=str(REACH), stage=1)
    obs, _ = env.reset(seed=0)
    assert obs["observation"].shape == (10,) and env.unwrapped.stage == 1


@pytest.mark.parametrize("file", sorted((REPO / "curricula").glob("*.yaml")), ids=lambda p: p.stem)
def test_every_shipped_stage_runs_one_second_without_warnings(file):
    env = StageEnv(file)
    for i in range(env.num_stages):
        env.set_stage(i)
        env.reset(seed=i)
        rng = np.random.default_rng(i)
        for _ in range(int(round(1.0 / env.dt))):
            obs, *_ = env.step(rng.uniform(-1, 1, 4))
        warnings = [mujoco.mjtWarning(k).name for k in range(len(env.data.warning)) if env.data.warning[k].number]
        assert not warnings, f"{file.name} stage {i}: {warnings}"
        assert np.all(np.isfinite(obs["observation"]))


PICK = REPO / "curricula" / "pick_and_place.yaml"
PANDA_PICK = REPO / "curricula" / "panda_pick_and_place.yaml"


def test_every_stage_starts_the_gripper_where_the_curriculum_puts_it():
    # The walls of stages 2-4 stand between Fetch's own start pose and the curriculum's: the arm
    # moves there with them out of its way (it was caught by the high wall before).
    env = StageEnv(PICK)
    first = env._sims[0].initial_gripper_xpos
    for sim in env._sims:
        np.testing.assert_allclose(sim.initial_gripper_xpos, first, atol=1e-6)
    np.testing.assert_allclose(first - env.world_from_table_m, (0.0, 0.25, 0.14), atol=0.01)
    for i in range(env.num_stages):  # and the obstacles are back where they were
        env.set_stage(i)
        obs, _ = env.reset(seed=0)
        before = obs["achieved_goal"].copy()
        for _ in range(30):
            obs, *_ = env.step(np.array([0.0, -1.0, 0.0, 1.0], np.float32))  # towards the walls
        y = obs["observation"][1] - env.world_from_table_m[1]
        # from stage 3 on the low wall (y = 0.04 .. 0.06, up to 0.3 m) stops the gripper at x = 0
        assert y > 0.06 if i >= 2 else y < -0.2
        np.testing.assert_allclose(obs["achieved_goal"][2], before[2], atol=0.01)  # the cube stays put
    env.close()


def test_a_start_inside_an_obstacle_is_refused_with_its_stage():
    import yaml

    data = yaml.safe_load(PICK.read_text())
    data["stages"][2]["add"].append({"name": "lid", "size_m": [0.3, 0.3, 0.04], "pos_m": [0.0, 0.25, 0.18]})
    with pytest.raises(ValueError, match=r"stage 2 'low_wall': at the gripper's start \[0.0, 0.25, 0.16\] "
                                         r"\(gripper.start_m\) the robot's 'robot0:.*' is inside obstacle 'lid'"):
        StageEnv(Curriculum.model_validate(data))


@pytest.mark.parametrize("stage, ob, body", [
    (2, {"name": "lid", "size_m": [0.3, 0.3, 0.04], "pos_m": [0.0, 0.25, 0.30]}, "panda0_link7"),  # the hand
    (1, {"name": "lamp", "size_m": [0.06, 0.06, 0.06], "pos_m": [-0.332, 0.043, 0.65]}, "panda0_link3"),  # the elbow
])
def test_a_panda_start_inside_an_obstacle_is_refused_naming_the_link(stage, ob, body):
    """The Panda's links are panda0_*, not robot0:*: a box around its hand above the grip frame, or
    around its elbow far from the gripper, is found like one around Fetch's gripper."""
    import yaml

    data = yaml.safe_load(PANDA_PICK.read_text())
    data["stages"][stage]["add"].append(ob)
    name = data["stages"][stage]["name"]
    with pytest.raises(ValueError, match=rf"^stage {stage} '{name}': at the gripper's start \[0.0, 0.25, 0.16\] "
                                         rf"\(gripper.start_m\) the robot's '{body}' is inside obstacle '{ob['name']}'$"):
        StageEnv(Curriculum.model_validate(data))


def test_is_robot_name_knows_both_robots_parts():
    from coher_kit.robots import is_robot_name

    env = StageEnv(PANDA_PICK, stage=0)
    m = env._sims[0].model
    bodies = [m.body(i).name for i in range(m.nbody)]
    assert [b for b in bodies if not is_robot_name(b)] == ["world", "floor0", "table0", "object0"]
    env.close()
    env = StageEnv(PICK, stage=0)
    m = env._sims[0].model
    robot = [m.body(i).name for i in range(m.nbody) if is_robot_name(m.body(i).name)]
    assert robot and all(b.startswith("robot0:") for b in robot)
    env.close()
    assert is_robot_name("panda_stand") and is_robot_name("panda0_link4") and is_robot_name("robot0:grip")
    for other in ("obstacle0", "robot", "robot0", "pandas", "panda_shelf", "panda0"):
        assert not is_robot_name(other), other


def test_obstacle_boxes_are_the_stages_boxes_in_the_observation_frame():
    env = StageEnv(PICK, stage=3)
    env.reset(seed=0)
    table = np.asarray(env.world_from_table_m)
    boxes = env.obstacle_boxes()
    got = sorted((tuple(np.round(c - table, 6)), tuple(np.round(h, 6))) for c, h, _ in boxes)
    assert got == sorted([((0.15, 0.05, 0.25), (0.1, 0.01, 0.25)), ((-0.1, 0.05, 0.15), (0.15, 0.01, 0.15)),
                          ((0.15, -0.1, 0.45), (0.1, 0.01, 0.45))])
    assert all(np.allclose(r, np.eye(3)) for *_, r in boxes)
    env.set_stage(0)
    assert env.obstacle_boxes() == []
    env.set_stage(3)
    env.set_difficulty(0.0)
    assert env.obstacle_boxes() == []  # at difficulty 0 they are gone
    env.close()


def test_hand_extents_bound_the_fingers_and_the_held_cube():
    env = StageEnv(PICK)
    obs, _ = env.reset(seed=0)
    lo, hi = env.hand_extents()
    assert np.all(lo < 0) and np.all(hi > 0)
    assert 0.04 < -lo[1] < 0.1 and 0.1 < hi[2] < 0.3  # the fingers' span, the wrist above the grip
    cube = obs["observation"][3:6] - obs["observation"][:3]
    lo_c, hi_c = env.hand_extents(with_object=True)
    np.testing.assert_array_less(lo_c, np.minimum(lo, cube - 0.025) + 1e-9)
    np.testing.assert_array_less(np.maximum(hi, cube + 0.025) - 1e-9, hi_c)
    env.close()


def test_a_non_bool_grasped_is_refused_where_the_fingers_are_free():
    env = StageEnv(REPO / "curricula" / "pick_and_place.yaml", stage=0)
    try:
        with pytest.raises(ValueError, match="^reset option 'grasped' must be true or false; got 'yes'$"):
            env.reset(options={"grasped": "yes"})
    finally:
        env.close()


def test_an_action_of_the_wrong_shape_is_named(push_env):
    push_env.reset(seed=0)
    with pytest.raises(ValueError, match=r"^action must have shape \(4,\); got \(3,\)$"):
        push_env.step(np.zeros(3))


def _first_step(env, seed, action):
    env.reset(seed=seed)
    return env.step(np.asarray(action, dtype=float))[0]["observation"]


def test_actions_are_clipped_to_the_unit_box(push_env):
    """Fetch's action space is [-1, 1]^4: a command of 5 moves the mocap as far as 1 does, in
    both directions (each step moves the target by at most 5 cm)."""
    for sign in (1.0, -1.0):
        far = _first_step(push_env, 2, [5.0 * sign, -5.0 * sign, 5.0 * sign, 0.0])
        unit = _first_step(push_env, 2, [1.0 * sign, -1.0 * sign, 1.0 * sign, 0.0])
        half = _first_step(push_env, 2, [0.5 * sign, -0.5 * sign, 0.5 * sign, 0.0])
        np.testing.assert_array_equal(far, unit)
        assert np.abs(unit[0:3] - half[0:3]).max() > 0.005  # the command does move the grip


def test_a_blocked_gripper_ignores_the_finger_command():
    """Panda push has finger actuators but blocked fingers (Fetch's block_gripper): the finger
    command is replaced by 0, so the actuators hold the fingers where they are, whatever a[3]."""
    env = StageEnv(REPO / "curricula" / "panda_push.yaml", stage=0)
    try:
        assert env.block_gripper and env.model.nu == 2
        runs = []
        for finger in (1.0, -1.0):
            env.reset(seed=4)
            rng = np.random.default_rng(8)
            seq = []
            for _ in range(6):
                obs = env.step(np.array([*rng.uniform(-1, 1, 3), finger]))[0]["observation"]
                seq.append(obs)
                # position actuators commanded to the fingers' own (closed) position
                np.testing.assert_allclose(env.data.ctrl, 0.0, atol=1e-6)
            runs.append(np.array(seq))
        np.testing.assert_array_equal(runs[0], runs[1])
    finally:
        env.close()


@pytest.mark.parametrize("file", ["pick_and_place.yaml", "panda_pick_and_place.yaml", "panda_push.yaml"])
def test_every_actuator_is_a_position_actuator(file):
    """The step's command is qpos + action for biased (position) actuators, as Fetch's
    ctrl_set_action; both robots have only those, so the branch for plain motors is never taken."""
    env = StageEnv(REPO / "curricula" / file, stage=0)
    try:
        assert env.model.nu == 2 and np.all(env.model.actuator_biastype != 0)
    finally:
        env.close()


def test_step_at_exactly_the_threshold_is_not_a_success_and_not_penalised(push_env):
    """The step's reward and is_success follow Fetch's two rules at the boundary: reward
    -(d > threshold) is 0.0 and is_success (d < threshold) is 0.0. The distance is made exact by
    replaying the same seeded step with the threshold set to the distance it gave."""
    threshold = push_env.distance_threshold
    try:
        push_env.reset(seed=9)
        o, r, *_, info = push_env.step(np.zeros(4))
        d = math.dist(o["achieved_goal"].tolist(), o["desired_goal"].tolist())
        assert d > 0.05 and r == -1.0 and info["is_success"] == 0.0
        push_env.distance_threshold = d
        push_env.reset(seed=9)
        o2, r2, *_, info2 = push_env.step(np.zeros(4))
        np.testing.assert_array_equal(o2["observation"], o["observation"])
        assert r2 == 0.0 and info2["is_success"] == 0.0
        push_env.distance_threshold = np.nextafter(push_env.distance_threshold, np.inf)
        push_env.reset(seed=9)
        _, r3, *_, info3 = push_env.step(np.zeros(4))
        assert r3 == 0.0 and info3["is_success"] == 1.0
    finally:
        push_env.distance_threshold = threshold
