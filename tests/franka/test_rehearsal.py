"""`coher-kit rehearse`: a policy through the sim-to-real adapter in a cell built from a layout, with
the perturbations of a real cell."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from coher_kit.cli import app
from coher_kit.franka._io import select_stage
from coher_kit.franka.export import export_franka
from coher_kit.franka.layout import build_layout
from coher_kit.franka.mounting import DEFAULT_MOUNTING
from coher_kit.franka.rehearsal import (CONDITIONS, GRASPED_M, CubeCamera, Perturbations, RehearsalError,
                                        cell_curricula, rehearse)
from coher_kit.train.demos import ScriptedPickAndPlace
from tests.franka.conftest import PICK_AND_PLACE, ROOT

TINY = ROOT / "tests" / "train" / "fixtures" / "tiny.yaml"


@pytest.fixture(scope="module")
def open_table(pick_and_place):
    return build_layout(pick_and_place, select_stage(pick_and_place, 0), DEFAULT_MOUNTING, "p", "0" * 64)


def test_a_scripted_pick_keeps_its_success_under_a_real_cells_perturbations(open_table):
    r = rehearse(ScriptedPickAndPlace(), open_table, episodes=8, seed=0)
    assert list(r["conditions"]) == list(CONDITIONS)
    assert r["conditions"]["nominal"]["successes"] == 8
    assert r["conditions"]["all"]["success"] >= 0.9 * r["conditions"]["nominal"]["success"]
    assert r["ratio_all_to_nominal"] == r["conditions"]["all"]["success"] and r["target_ratio"] == 0.9


def test_a_camera_worse_than_the_grasp_tolerance_breaks_the_grasp(open_table):
    """The perturbation really reaches the policy: 3 cm of camera noise (the script closes the
    fingers once the cube it sees is within 1 cm of the grip)."""
    p = Perturbations(camera_noise_m=0.03, drop_rate=0.0)
    r = rehearse(ScriptedPickAndPlace(), open_table, episodes=8, seed=0, perturbations=p, conditions=("nominal", "camera"))
    assert r["conditions"]["nominal"]["successes"] == 8
    assert r["conditions"]["camera"]["successes"] <= 4
    assert "ratio_all_to_nominal" not in r


def test_the_camera_is_noisy_and_drops_frames_and_the_gripper_reports_a_held_cube():
    p = Perturbations(camera_noise_m=0.004, camera_hz=1e6, drop_rate=0.25)  # a frame before every step
    cam = CubeCamera(p, 0.04, np.random.default_rng(0))
    cube, grip = np.array([1.3, 1.0, 0.425]), np.array([1.3, 1.0, 0.5])
    seen = np.array([cam.estimate(cube, grip, clamped=False) for _ in range(4000)])
    assert np.allclose(seen.std(axis=0), 0.004, rtol=0.1) and np.allclose(seen.mean(axis=0), cube, atol=5e-4)
    repeats = np.mean(np.all(seen[1:] == seen[:-1], axis=1))  # a lost frame repeats the last one received
    assert 0.2 < repeats < 0.3
    # closing on the cube: from then on the cube is where the gripper is, plus the offset seen then
    near = cube + np.array([0.0, 0.0, GRASPED_M / 2])
    first = cam.estimate(cube, near, clamped=True)
    offset = first - near
    assert np.linalg.norm(offset) < GRASPED_M
    for dz in (0.05, 0.10, 0.20):
        np.testing.assert_allclose(cam.estimate(cube, near + [0, 0, dz], clamped=True), near + [0, 0, dz] + offset)
    # released: the camera again (noisy, not the gripper's)
    assert not np.allclose(cam.estimate(cube, near + [0, 0, 0.2], clamped=False), near + [0, 0, 0.2] + offset)


def test_refit_re_measures_a_held_cubes_offset_from_every_frame_and_moves_it_with_the_gripper_between():
    p = Perturbations(camera_noise_m=0.0, camera_hz=1e6, drop_rate=0.5, held_cube="refit")
    cam = CubeCamera(p, 0.04, np.random.default_rng(0))
    cube, grip = np.array([1.3, 1.0, 0.425]), np.array([1.3, 1.0, 0.44])
    assert np.allclose(cam.estimate(cube, grip, clamped=False), cube)  # the first frame is never lost
    got, moved = [], []
    for k in range(1, 200):  # carried up 1 mm a step, slipping 0.1 mm a step in the hand
        g, c = grip + [0, 0, 0.001 * k], cube + [0, 0, 0.0009 * k]
        got.append(cam.estimate(c, g, clamped=True))
        moved.append((g, c))
    fresh = [np.allclose(e, c) for e, (g, c) in zip(got, moved)]  # a frame came: the cube where it is
    assert 0.35 < np.mean(fresh) < 0.65
    assert fresh[0]  # seed 0: the frame at the grasp came (else the last free frame would stand)
    for k in range(1, len(got)):  # a lost frame: the gripper's position with the last offset seen
        if not fresh[k]:
            last = max(j for j in range(k) if fresh[j])
            np.testing.assert_allclose(got[k], moved[k][0] + (moved[last][1] - moved[last][0]))
    # the paper's rule keeps the offset seen at the grasp, whatever the cube does in the hand
    paper = CubeCamera(dataclasses.replace(p, held_cube="gripper"), 0.04, np.random.default_rng(0))
    paper.estimate(cube, grip, clamped=False)
    first = paper.estimate(cube + [0, 0, 0.0009], grip + [0, 0, 0.001], clamped=True)
    offset = first - (grip + [0, 0, 0.001])
    np.testing.assert_allclose(paper.estimate(cube + [0, 0, 0.09], grip + [0, 0, 0.1], clamped=True),
                               grip + [0, 0, 0.1] + offset)
    with pytest.raises(RehearsalError, match="held_cube must be one of gripper, refit, got 'camera'"):
        Perturbations(held_cube="camera")


def test_refit_with_smoothing_averages_the_cameras_noise_out_of_a_held_cubes_offset():
    held = np.array([0.0, 0.0, -0.02])
    errors = {}
    for smoothing in (0.0, 0.2):
        p = Perturbations(camera_noise_m=0.003, camera_hz=1e6, drop_rate=0.0, held_cube="refit", held_smoothing_s=smoothing)
        cam = CubeCamera(p, 0.04, np.random.default_rng(5))
        g = np.array([1.3, 1.0, 0.45])
        cam.estimate(g + held, g, clamped=False)
        errors[smoothing] = np.array([cam.estimate(g + held, g, clamped=True) - (g + held) for _ in range(400)])[20:]
    # raw: each frame's noise whole; averaged with a time constant of 5 frames: alpha = 1 - exp(-1/5),
    # the noise times sqrt(alpha / (2 - alpha)) = 0.32
    assert np.allclose(errors[0.0].std(axis=0), 0.003, rtol=0.15)
    assert np.allclose(errors[0.2].std(axis=0), 0.003 * 0.32, rtol=0.3)
    assert np.abs(errors[0.2].mean(axis=0)).max() < 0.001  # unbiased
    with pytest.raises(RehearsalError, match="held_smoothing_s must be at least 0, got -1"):
        Perturbations(held_smoothing_s=-1)


@pytest.mark.parametrize("mode", ["gripper", "refit"])
def test_a_30_hz_camera_shows_a_rigidly_carried_cube_where_it_is(mode):
    """A frame is the cube at the frame's time, up to a step before the control step: the offset is
    taken against the gripper at that time too, or a cube carried fast seems to lag in the hand."""
    cam = CubeCamera(Perturbations(camera_noise_m=0.0, drop_rate=0.0, held_cube=mode), 0.04, np.random.default_rng(0))
    held = np.array([0.0, 0.0, -0.02])  # the cube 2 cm under the grip, carried with it
    grip0 = np.array([1.3, 1.0, 0.45])
    cam.estimate(grip0 + held, grip0, clamped=False)
    for k in range(1, 40):  # 2.2 cm a step along x
        g = grip0 + [0.022 * k, 0.0, 0.0]
        np.testing.assert_allclose(cam.estimate(g + held, g, clamped=True), g + held, atol=1e-9)


def test_a_perfect_camera_shows_a_held_cube_still_against_the_gripper(open_table):
    """The camera's cube velocity is a displacement per step; the grip's it is taken against must be
    one too (the observation's own grip velocity is instantaneous, below the step's mean while the
    arm eases off), or a cube held in the fingers looks as if it slid."""
    from coher_kit.franka.adapter import CommandAdapter
    from coher_kit.franka.backends import EnvBackend
    from coher_kit.franka.rehearsal import play_episode
    from coher_kit.sim.env import StageEnv

    class Carry(ScriptedPickAndPlace):
        seen: list

        def act(self, obs):
            self.seen.append(np.append(obs["observation"], self.phase == "carry"))  # carrying it to the goal
            return super().act(obs)

    env = StageEnv(PICK_AND_PLACE, stage=0)
    try:
        adapter = CommandAdapter.from_layout(open_table)
        pol = Carry()
        pol.seen = []
        p = Perturbations(camera_noise_m=0.0, camera_hz=1e6, drop_rate=0.0).only("camera")
        assert play_episode(pol, EnvBackend(env, adapter), adapter, p, seed=0, rng=np.random.default_rng(0)) == 1.0
        obs = np.array(pol.seen)
        carrying = np.linalg.norm(obs[:, 20:23], axis=1) > 0.005  # the gripper moving, the cube in it
        carrying &= obs[:, 25] == 1
        assert carrying.sum() >= 5
        assert np.abs(obs[carrying, 14:17]).max() < 0.002  # it moved 5+ mm a step, the cube with it
    finally:
        env.close()


def test_a_slow_camera_repeats_frames_between_its_shots():
    cam = CubeCamera(Perturbations(camera_noise_m=0.001, camera_hz=10.0, drop_rate=0.0), 0.04, np.random.default_rng(1))
    seen = [tuple(cam.estimate(np.array([1.0, 1.0, 0.4]), np.zeros(3), False)) for _ in range(25)]  # 1 s
    assert len(set(seen)) == 10  # 10 frames in one second of 25 control steps


def test_latency_holds_the_gripper_for_its_steps(open_table):
    from coher_kit.franka.adapter import CommandAdapter
    from coher_kit.franka.backends import EnvBackend
    from coher_kit.franka.rehearsal import play_episode
    from coher_kit.sim.env import StageEnv

    class Right:
        def __init__(self):
            self.xs = []

        def act(self, obs):
            self.xs.append(float(obs["observation"][0]))
            return np.array([1.0, 0.0, 0.0, 1.0])

    env = StageEnv(PICK_AND_PLACE, stage=0)
    try:
        moved = {}
        for k in (0, 2):
            pol, adapter = Right(), CommandAdapter.from_layout(open_table)
            p = Perturbations(latency_steps=k).only("latency")  # latency alone
            play_episode(pol, EnvBackend(env, adapter), adapter, p, seed=0, rng=np.random.default_rng(0),
                         predict_latency=False)
            moved[k] = np.diff(pol.xs[:9])
        assert np.all(moved[0][:5] > 0.01)  # moving from the first step
        assert np.all(np.abs(moved[2][:2]) < 0.002) and moved[2][2] > 0.01  # two steps late
        # then as fast as without latency: each late displacement starts where the gripper is when it
        # is sent (an absolute target made from the position seen k steps before would drag it back)
        np.testing.assert_allclose(moved[2][2:8], moved[0][:6], atol=0.002)
    finally:
        env.close()


def test_the_policy_sees_the_gripper_where_it_will_be_when_its_command_runs(open_table):
    from coher_kit.franka.adapter import CommandAdapter
    from coher_kit.franka.backends import EnvBackend
    from coher_kit.franka.rehearsal import play_episode
    from coher_kit.sim.env import StageEnv

    class Right:  # records what it is shown and where the gripper really is
        def __init__(self, backend):
            self.backend, self.seen, self.true = backend, [], []

        def act(self, obs):
            self.seen.append(obs["observation"][:3].copy())
            self.true.append(self.backend.obs["observation"][:3].copy())
            return np.array([0.6, 0.0, 0.0, 1.0])

    env = StageEnv(PICK_AND_PLACE, stage=0)
    try:
        k, adapter = 2, CommandAdapter.from_layout(open_table)
        backend = EnvBackend(env, adapter)
        pol = Right(backend)
        play_episode(pol, backend, adapter, Perturbations(latency_steps=k).only("latency"), seed=0,
                     rng=np.random.default_rng(0))
        seen, true = np.array(pol.seen), np.array(pol.true)
        # at a steady speed the shown position is near the true one k steps later: the velocity at
        # a step's end is below the step's mean (the mocap pull eases off), so a part of the k
        # steps' motion (about 3.8 cm here) is left, not all of it as without the prediction
        ahead = true[6 + k:12 + k, 0] - true[6:12, 0]
        assert np.all(ahead > 0.03)
        assert np.all(np.abs(seen[6:12, 0] - true[6 + k:12 + k, 0]) < 0.35 * ahead)
        assert np.all(seen[6:12, 0] > true[6:12, 0] + 0.5 * ahead)
    finally:
        env.close()


def test_predict_ahead_moves_a_held_cube_with_the_gripper_only():
    from coher_kit.franka.adapter import predict_ahead

    o = np.zeros(25)
    o[0:3], o[3:6], o[20:23] = (1.0, 0.5, 0.4), (1.0, 0.5, 0.38), (0.01, -0.02, 0.0)
    o[6:9] = o[3:6] - o[0:3]
    obs = {"observation": o, "achieved_goal": o[3:6].copy(), "desired_goal": np.array([1.2, 0.4, 0.5])}
    free, held = predict_ahead(obs, 3, held=False), predict_ahead(obs, 3, held=True)
    np.testing.assert_allclose(free["observation"][0:3], (1.03, 0.44, 0.4))
    np.testing.assert_allclose(free["observation"][3:6], o[3:6])  # a cube on the table stays
    np.testing.assert_allclose(free["observation"][6:9], o[3:6] - (1.03, 0.44, 0.4))
    np.testing.assert_allclose(held["observation"][3:6], (1.03, 0.44, 0.38))
    np.testing.assert_allclose(held["achieved_goal"], (1.03, 0.44, 0.38))
    np.testing.assert_allclose(held["observation"][6:9], o[6:9])
    np.testing.assert_array_equal(predict_ahead(obs, 0, held=True)["observation"], o)
    assert obs["observation"][0] == 1.0  # the observation given is left as it was


def test_obstacles_move_by_their_measurement_error_only(stage4_export):
    result, _ = stage4_export
    nominal, real, shifts = cell_curricula(result.layout, 0.01, 300, np.random.default_rng(0))
    want = {o.name: o for o in nominal.stages[0].obstacles}
    d = {name: [] for name in want}
    for cell, moved in zip(real, shifts):
        assert cell.model_dump(exclude={"stages"}) == nominal.model_dump(exclude={"stages"})  # only the walls
        for o in cell.stages[0].obstacles:
            w = want[o.name]
            assert (o.size_m, o.yaw_deg) == (w.size_m, w.yaw_deg)
            dxy = np.subtract(o.pos_m[:2], w.pos_m[:2])
            np.testing.assert_allclose(dxy, moved[o.name], atol=1e-9)
            assert o.pos_m[2:] == w.pos_m[2:]  # heights as measured
            d[o.name].append(dxy)
    for name, v in d.items():
        assert np.allclose(np.std(v, axis=0), 0.01, rtol=0.15), name


def test_an_obstacle_error_reaches_the_compiled_cell(stage4_export):
    """The cell the policy meets has the walls where the errors put them, past the table edge too."""
    from coher_kit.sim.env import StageEnv

    result, _ = stage4_export
    nominal, real, shifts = cell_curricula(result.layout, 0.02, 1, np.random.default_rng(3))
    pos = {}
    for key, cur in (("measured", nominal), ("real", real[0])):
        env = StageEnv(cur, stage=0)
        env.reset(seed=0)
        pos[key] = {name: env.unwrapped._sim.data.geom(name).xpos.copy() for name in shifts[0]}
        env.close()
    for name, (dx, dy) in shifts[0].items():
        np.testing.assert_allclose(pos["real"][name] - pos["measured"][name], [dx, dy, 0.0], atol=1e-6)


def test_bad_settings_are_refused():
    with pytest.raises(RehearsalError, match="drop_rate must be in"):
        Perturbations(drop_rate=1.0)
    with pytest.raises(RehearsalError, match="camera_noise_m must be at least 0"):
        Perturbations(camera_noise_m=-1.0)
    with pytest.raises(RehearsalError, match="unknown condition 'wind'"):
        Perturbations().only("wind")


@pytest.fixture(scope="module")
def pick_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("rehearse")
    r = CliRunner().invoke(app, ["train", str(PICK_AND_PLACE), "--config", str(TINY), "--no-progress",
                                 "--max-episodes", "2", "--set", "demo_episodes=2", "--run-dir", str(d / "run")])
    assert r.exit_code == 0, r.output
    export_franka(PICK_AND_PLACE, 0, d / "cell", DEFAULT_MOUNTING)
    export_franka(ROOT / "curricula" / "panda_pick_and_place.yaml", 0, d / "panda_cell", None)
    export_franka(ROOT / "curricula" / "reach_wall.yaml", 0, d / "reach_cell", None)
    return d


def test_the_command_prints_json_and_a_summary_and_writes_the_result(pick_run):
    out = pick_run / "rehearsal.json"
    r = CliRunner().invoke(app, ["rehearse", str(pick_run / "run"), str(pick_run / "cell" / "layout.json"),
                                 "--episodes", "2", "--no-progress", "--out", str(out)])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert json.loads(out.read_text()) == doc
    assert list(doc["conditions"]) == list(CONDITIONS) and doc["episodes"] == 2
    assert doc["perturbations"] == {"obstacle_error_m": 0.01, "camera_noise_m": 0.003, "camera_hz": 30.0,
                                    "drop_rate": 0.1, "latency_steps": 1, "cells": 5, "held_cube": "gripper",
                                    "held_smoothing_s": 0.0}
    lines = r.stderr.strip().splitlines()
    assert lines[0].endswith("('open_table'), 2 tasks each:") and lines[1].startswith("  nominal ")


@pytest.mark.parametrize("cell, message", [
    ("panda_cell", "the layout is a pick_and_place cell for robot 'panda'; the run trained pick_and_place on 'fetch' (export the layout from the run's curriculum)"),
    ("reach_cell", "a reach cell has no cube to rehearse with"),
])
def test_a_cell_the_policy_was_not_trained_for_is_refused(pick_run, cell, message):
    layout = pick_run / cell / "layout.json"
    r = CliRunner().invoke(app, ["rehearse", str(pick_run / "run"), str(layout), "--no-progress"])
    assert r.exit_code == 1 and r.stdout == ""
    assert r.stderr.strip() == f"error: coher-kit rehearse: {layout}: {message}", r.stderr


def test_a_bad_value_is_exit_code_2(pick_run):
    r = CliRunner().invoke(app, ["rehearse", str(pick_run / "run"), str(pick_run / "cell" / "layout.json"),
                                 "--drop-rate", "1.5"])
    assert r.exit_code == 2 and "'--drop-rate'" in r.stderr
    r = CliRunner().invoke(app, ["rehearse", str(pick_run / "run"), str(pick_run / "cell" / "layout.json"),
                                 "--held-cube", "camera"])
    assert r.exit_code == 2 and "'--held-cube'" in r.stderr


def test_the_command_rehearses_with_the_offset_re_measured(pick_run):
    r = CliRunner().invoke(app, ["rehearse", str(pick_run / "run"), str(pick_run / "cell" / "layout.json"),
                                 "--episodes", "1", "--no-progress", "--held-cube", "refit", "--held-smoothing-ms", "200"])
    assert r.exit_code == 0, r.output
    got = json.loads(r.stdout)["perturbations"]
    assert (got["held_cube"], got["held_smoothing_s"]) == ("refit", 0.2)
