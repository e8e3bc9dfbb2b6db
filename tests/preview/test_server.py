"""The viewer without a browser: loopback binding, real port, stages, live reload, env tasks."""

from __future__ import annotations

import shutil
import socket
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from coher_kit.curriculum.problems import CurriculumError
from coher_kit.preview import convert, stages
from coher_kit.preview.server import PreviewServer
from coher_kit.sim.compiler import CompileError
from coher_kit.sim.env import StageEnv
from tests.preview.browser import free_port, port_is_free

REPO = Path(__file__).resolve().parents[2]
PUSH = REPO / "curricula" / "push.yaml"
REACH = REPO / "curricula" / "reach_wall.yaml"


@pytest.fixture(scope="module")
def push_server():
    server = PreviewServer(PUSH, port=free_port(), poll_s=None)
    yield server
    server.stop()


@pytest.fixture
def reach_copy(tmp_path):
    path = tmp_path / "reach_wall.yaml"
    shutil.copy(REACH, path)
    return path


def test_busy_port_moves_on_and_url_names_the_real_one():
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        taken = busy.getsockname()[1]
        server = PreviewServer(REACH, port=taken, poll_s=None)
        try:
            assert server.port != taken
            assert server.url == f"http://127.0.0.1:{server.port}"
            with urllib.request.urlopen(server.url, timeout=10) as r:
                assert r.status == 200
        finally:
            server.stop()
    assert port_is_free(server.port)  # stopped: nothing listens there any more


def test_stage_switch_adds_obstacles_and_keeps_robot_nodes(push_server):
    s = push_server
    s.show_stage(0)
    robot = {n: h for n, (_, h) in s.drawer._nodes.items() if "robot0" in n}
    assert not [n for n in s.drawer.node_names() if "obstacle" in n]
    s.gui_stage.value = s.scenes[3].title  # what the dropdown does
    assert s.index == 3
    assert [n for n in s.drawer.node_names() if "obstacle" in n] == [
        "/stage/geom/obstacle0", "/stage/geom/obstacle1", "/stage/geom/obstacle2"]
    assert all(s.drawer._nodes[n][1] is h for n, h in robot.items())  # meshes not re-sent
    assert "obstacle2: 0.200 x 0.020 x 0.100 m at (+0.000, -0.100, +0.050)" in s.gui_info.content
    assert "delta (promotion success rate): 0.9" in s.gui_info.content
    assert "cube contacts: condim 6, friction [1, 0.005, 0.0001]" in s.gui_info.content  # the authors' stages 2-4
    s.show_stage(0)
    assert "cube contacts: condim 3, friction [1, 0.005, 0.0001]" in s.gui_info.content  # the open table


def test_regions_toggle_hides_only_the_regions(push_server):
    s = push_server
    s.gui_regions.value = False
    try:
        vis = {n: h.visible for n, (_, h) in s.drawer._nodes.items()}
        assert vis["/stage/site/object_region"] is False and vis["/stage/site/goal_region"] is False
        others = [vis[n] for n, role in s.drawer._roles.items() if role not in convert.REGION_ROLES + ("mocap",)]
        assert len(others) > 15 and all(others)
    finally:
        s.gui_regions.value = True
    assert s.drawer._nodes["/stage/site/goal_region"][1].visible is True


def test_scene_is_the_env_episode_start(push_server):
    env = StageEnv(PUSH, stage=2)
    obs, _ = env.reset(seed=stages.SCENE_SEED)
    scene = push_server.scenes[2]
    prims = {p.label: p for p in scene.prims}
    np.testing.assert_allclose(prims["object0"].position, obs["achieved_goal"], atol=1e-9)
    np.testing.assert_allclose(prims["target0"].position, obs["desired_goal"], atol=1e-9)
    grip = [p for p in scene.prims if p.label == "robot0:gripper_link"][0]
    assert np.linalg.norm(np.subtract(grip.position, env.initial_gripper_xpos)) < 0.15  # after Fetch's set-up


def test_sampled_pairs_are_the_env_resets(push_server):
    s = push_server
    s.show_stage(3)
    cubes, goals = s.sample_pairs(20)
    env = StageEnv(PUSH, stage=3)
    seed0 = s._round * 100_000
    for k in (0, 7, 19):
        obs, _ = env.reset(seed=seed0 + k)
        np.testing.assert_array_equal(cubes[k], obs["achieved_goal"])
        np.testing.assert_array_equal(goals[k], obs["desired_goal"])
    assert len({tuple(c) for c in cubes}) == 20
    assert s.server.scene._handle_from_node_name.get("/tasks/cubes") is not None
    assert s.gui_task_info.content.startswith("20 tasks of stage 3")
    s.clear_pairs()
    assert s.server.scene._handle_from_node_name.get("/tasks/cubes") is None


def test_rollout_moves_the_robot_and_reports(reach_copy):
    s = PreviewServer(reach_copy, port=free_port(), poll_s=None)
    try:
        grip = "/stage/geom/robot0_gripper_link"
        before = np.array(s.drawer._nodes[grip][1].position)
        thread = s.start_rollout()
        assert s.start_rollout() is None  # one at a time
        thread.join(timeout=30)
        after = np.array(s.drawer._nodes[grip][1].position)
        assert np.linalg.norm(after - before) > 0.01
        assert s.gui_task_info.content.startswith("rollout (seed 1) of stage 0: 50 steps")
        s.show_stage(0)  # back to the episode start
        np.testing.assert_allclose(s.drawer._nodes[grip][1].position, before)
    finally:
        s.stop()


def test_live_reload_keeps_last_good_scene_and_shows_problems(reach_copy):
    s = PreviewServer(reach_copy, port=free_port(), poll_s=None)
    try:
        s.show_stage(1)
        good = s.scenes
        text = reach_copy.read_text()
        reach_copy.write_text(text.replace("size_m: [0.20, 0.02, 0.20]", "size_m: [0.20, -0.02, 0.20]"))
        assert s.reload() is False
        assert s.scenes is good and s.index == 1
        assert "reach_wall.yaml:28: stages[1].add[0].size_m" in s.gui_problems.content
        assert "showing the last valid version" in s.gui_problems.content
        reach_copy.write_text(text.replace("size_m: [0.20, 0.02, 0.20]", "size_m: [0.30, 0.02, 0.20]"))
        assert s.reload() is True
        assert s.scene.obstacles[0].size_m == pytest.approx((0.30, 0.02, 0.20))
        assert "error" not in s.gui_problems.content
        assert s.drawer._nodes["/stage/geom/wall"][1] is not None
        # a stage fewer: the dropdown follows and the shown stage stays in range
        reach_copy.write_text(text[: text.index("  - name: wall")])
        assert s.reload() is True
        assert s.gui_stage.options == ("0: open",) and s.index == 0 and s.gui_stage.value == "0: open"
        assert not [n for n in s.drawer.node_names() if n.endswith("/wall")]
    finally:
        s.stop()


def test_file_watcher_redraws_on_change(reach_copy):
    s = PreviewServer(reach_copy, port=free_port(), poll_s=0.05)
    try:
        reach_copy.write_text(reach_copy.read_text().replace("name: wall,", "name: tall_wall,"))
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and "tall_wall" not in [o.name for o in s.scenes[1].obstacles]:
            time.sleep(0.05)
        assert [o.name for o in s.scenes[1].obstacles] == ["tall_wall"]
    finally:
        s.stop()


def test_invalid_file_and_stage_refused_before_binding(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [\n")
    with pytest.raises(CurriculumError):
        PreviewServer(bad, port=free_port(), poll_s=None)
    with pytest.raises(CompileError, match=r"no stage '5' in curriculum 'reach_wall' \(stages: 0 open, 1 wall\)"):
        PreviewServer(REACH, port=free_port(), stage=5, poll_s=None)

