"""Learning from demonstrations (Nair et al. 2018): the scripted demonstrations and the trainer's
demonstration buffer (the Q-filtered behaviour-cloning loss is tested with the agent, in
test_ddpg.py)."""

from __future__ import annotations

from pathlib import Path

import gymnasium
import numpy as np
import pytest

from coher_kit.train.config import TrainConfig, demo_batch
from coher_kit.train.demos import CarryPlanner, record_demonstrations
from coher_kit.train.envs import curriculum_task
from coher_kit.train.rundir import RunDir
from coher_kit.train.trainer import Trainer

from tests.train.test_trainer import _stop_at, identity, numbers

REPO = Path(__file__).resolve().parents[2]
PICK = REPO / "curricula" / "pick_and_place.yaml"
PUSH = REPO / "curricula" / "push.yaml"
THRESHOLD_M = 0.05


@pytest.fixture(scope="module")
def pick():
    return curriculum_task(PICK)


def test_the_demonstrations_reach_their_goals_in_the_air_too(pick):
    demos = record_demonstrations(pick, 12, seed=3)
    assert demos["obs"].shape == (12, 101, 25) and demos["actions"].shape == (12, 100, 4)
    assert demos["tries"] >= 12
    final = np.linalg.norm(demos["ag"][:, -1] - demos["g"][:, -1], axis=1)
    assert np.all(final < THRESHOLD_M)
    assert np.all(np.abs(demos["actions"]) <= 1.0)
    start_z = demos["ag"][:, 0, 2]
    in_air = demos["g"][:, 0, 2] > start_z + 0.05
    assert in_air.any() and (~in_air).any()
    # the cube was carried up to the air goals, and the fingers closed on it
    assert np.all(demos["ag"][in_air, :, 2].max(1) > start_z[in_air] + 0.05)
    assert np.all((demos["actions"][:, :, 3] < 0).any(1))


def test_the_demonstrations_depend_on_the_seed_alone(pick):
    a, b, c = (record_demonstrations(pick, 3, seed=s) for s in (5, 5, 6))
    for k in ("obs", "actions", "g"):
        np.testing.assert_array_equal(a[k], b[k])
    assert not np.array_equal(a["g"], c["g"])


def test_a_task_the_script_cannot_solve_is_refused_with_the_stage(pick):
    with pytest.raises(ValueError, match=r"reached its goal in 0 of 3 episodes on stage 'open_table' .* "
                                         r"--set demo_episodes=0 trains without"):
        record_demonstrations(_task_with(pick, _never_succeeds(pick.make_env)), 1, seed=0)
    # the script gives up once its first 20 all failed, not after 3 x 100
    with pytest.raises(ValueError, match=r"in 0 of 20 episodes"):
        record_demonstrations(_task_with(pick, _never_succeeds(pick.make_env)), 100, seed=0)


def test_a_first_stage_with_walls_is_demonstrated_without_them():
    walled = curriculum_task(REPO / "curricula" / "final" / "pick_and_place.yaml")
    demos = record_demonstrations(walled, 3, seed=0)  # the straight carry would hit the tall wall
    assert demos["tries"] <= 4
    env = walled.make_env()
    try:
        assert env.unwrapped.difficulty == 1.0  # the training envs keep their walls
    finally:
        env.close()


WALL = (np.array([0.0, 0.0, 0.15]), np.array([0.25, 0.01, 0.15]), np.eye(3))  # across the table, 0.3 m tall, at y = 0
ROOM = dict(lo=(-0.25, -0.35, 0.0), hi=(0.25, 0.35, 0.6))
CUBE = ((-0.025, -0.025, -0.025), (0.025, 0.025, 0.025))  # a hand that is just the cube it holds


def test_the_carry_goes_straight_where_it_can_and_over_a_wall_where_it_must():
    planner = CarryPlanner([WALL], **ROOM, extents=CUBE)
    np.testing.assert_array_equal(planner.plan((0.0, 0.2, 0.03), (0.1, 0.3, 0.2)), [[0.0, 0.2, 0.03], [0.1, 0.3, 0.2]])
    start, goal = np.array([0.0, 0.2, 0.03]), np.array([0.05, -0.2, 0.03])
    assert not planner.free_segment(start, goal)
    path = planner.plan(start, goal)
    np.testing.assert_array_equal(path[0], start)
    np.testing.assert_array_equal(path[-1], goal)
    assert all(planner.free_segment(a, b) for a, b in zip(path[:-1], path[1:]))
    crossing = path[np.argmin(np.abs(path[:, 1]))]
    assert path[:, 2].max() >= 0.3 + 0.025 + planner.CLEARANCE_M  # the cube's bottom clears the wall's top
    assert len(path) <= 5 and crossing[2] < 0.45  # pulled taut: up, over and down, not a staircase
    length = np.linalg.norm(np.diff(path, axis=0), axis=1).sum()
    assert length < 1.15 * (2 * np.hypot(0.2, 0.3 + 0.04 - 0.03))  # near the shortest way over


def test_the_hand_is_kept_clear_of_a_wall_and_a_closed_wall_has_no_path():
    wide = CarryPlanner([WALL], **ROOM, extents=((-0.05, -0.1, -0.025), (0.05, 0.1, 0.2)))
    assert wide.blocked(np.array([[0.0, 0.12, 0.1]]))[0]  # the hand's 0.1 m side would touch the wall
    assert not CarryPlanner([WALL], **ROOM, extents=CUBE).blocked(np.array([[0.0, 0.12, 0.1]]))[0]
    tall = (np.zeros(3), np.array([0.3, 0.01, 0.7]), np.eye(3))  # up to the planner's ceiling and beyond
    assert CarryPlanner([tall], **ROOM, extents=CUBE).plan((0.0, 0.2, 0.03), (0.0, -0.2, 0.03)) is None
    # a box turned by 90 degrees about z lies along y
    turned = (np.array([0.0, 0.0, 0.15]), np.array([0.25, 0.01, 0.15]), np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]))
    planner = CarryPlanner([turned], **ROOM, extents=CUBE)
    assert planner.blocked(np.array([[0.0, 0.2, 0.1]]))[0] and not planner.blocked(np.array([[0.2, 0.0, 0.1]]))[0]


def test_the_demonstrations_of_the_low_wall_carry_the_cube_over_it(pick):
    demos = record_demonstrations(pick, 4, seed=3, stage=2, obstacles=True)
    assert demos["tries"] == 4
    table_z = demos["ag"][:, 0, 2] - 0.025
    final = np.linalg.norm(demos["ag"][:, -1] - demos["g"][:, -1], axis=1)
    assert np.all(final < THRESHOLD_M)
    # every cube started on the far side of the wall (y = 0.05 in the table frame) and crossed it
    # above its 0.3 m, at x < 0.05 where the wall is low
    wall_y = 0.75 + 0.05
    for ag, z0 in zip(demos["ag"], table_z):
        assert ag[0, 1] > wall_y > ag[-1, 1]
        i = int(np.argmax(ag[:, 1] < wall_y))
        assert ag[i, 2] - 0.025 > z0 + 0.3 and ag[i, 0] < 1.3 + 0.05
    # without its walls the same stage is carried in a straight line: no detour over 0.3 m
    flat = record_demonstrations(pick, 4, seed=3, stage=2)
    assert not np.all(flat["ag"][:, :, 2].max(1) - 0.025 > table_z + 0.3)


@pytest.mark.parametrize("robot, stage", [("fetch", 1), ("fetch", 3), ("panda", 1), ("panda", 2), ("panda", 3)])
def test_the_planned_carry_solves_the_walled_stages_of_both_robots(robot, stage):
    # the Panda's hand is 0.21 m wide across the fingers against Fetch's 0.13 m: a few of its goals
    # close to the tall wall cannot be reached without touching it (26 of 30 reached on stage 4)
    task = curriculum_task(REPO / "curricula" / ("panda_pick_and_place.yaml" if robot == "panda" else "pick_and_place.yaml"))
    demos = record_demonstrations(task, 6, seed=1, stage=stage, obstacles=True)
    assert demos["tries"] <= (6 if robot == "fetch" else 8)


def test_demonstrations_of_an_open_stage_are_the_same_either_way(pick):
    a, b = record_demonstrations(pick, 3, seed=5), record_demonstrations(pick, 3, seed=5, obstacles=True)
    for k in ("obs", "actions", "g"):
        np.testing.assert_array_equal(a[k], b[k])


class _FarGoal(gymnasium.Wrapper):
    """The env with every goal 3 m beyond the table: out of the arm's reach."""

    def set_stage(self, index):
        self.env.unwrapped.set_stage(index)

    def reset(self, **kw):
        obs, info = self.env.reset(**kw)
        self.env.unwrapped.goal = obs["desired_goal"] + (3.0, 0.0, 0.0)
        return self.env.unwrapped._get_obs(), info


def _never_succeeds(make_env):
    return lambda: _FarGoal(make_env())


def _task_with(task, make_env):
    import dataclasses

    return dataclasses.replace(task, make_env=make_env)


# --- in the trainer ---------------------------------------------------------------------------


def test_cher_gets_the_demonstrations_added_to_its_selection(pick):
    tr = Trainer(pick, _cfg(method="cher", cher_candidates=16, cher_selected=8, max_episodes=3))
    try:
        tr.run()  # warm-up, then one episode's batches
        batch = tr._batch()
    finally:
        tr.close()
    assert batch.o.shape[0] == 8 + 8  # CHER's 8 and the 8 of demo_batch_size
    assert demo_batch(tr.cfg) == 8
    demo_obs = tr.demos.obs.reshape(-1, tr.demos.obs.shape[-1])
    assert all((demo_obs == o).all(1).any() for o in batch.o[8:])  # the last ones are the demonstrations'
    assert np.isfinite(tr.metrics[-1]["bc_loss"])


def _cfg(**kw) -> TrainConfig:
    return TrainConfig(hidden_sizes=(16, 16), batch_size=32, warmup_steps=200, batches_per_episode=2,
                       buffer_episodes=20, torch_threads=1, num_envs=1, seed=4, demo_episodes=3, demo_batch_size=8,
                       eval_every_episodes=3, test_rollouts=2, checkpoint_every_episodes=100, **kw)


def test_the_trainer_learns_from_its_demonstrations_and_logs_the_cloning(pick, tmp_path):
    tr = Trainer(pick, _cfg(max_episodes=6), RunDir.open(tmp_path / "run", identity(), resume=False))
    try:
        result = tr.run()
        demo_goals = tr.demos.g[:, 0].copy()
    finally:
        tr.close()
    assert tr.demos.size == 3
    np.testing.assert_array_equal(demo_goals, record_demonstrations(pick, 3, seed=4)["g"][:, 0])
    rows = result.metrics
    assert len(rows) == 2 and all(np.isfinite(r["bc_loss"]) and 0.0 <= r["q_filter_pass"] <= 1.0 for r in rows)
    events = RunDir.open(tmp_path / "run", identity(), resume=True).read_events()
    assert {"event": "demonstrations", "episodes": 0, "env_steps": 0, "demonstrations": 3, "demo_stages": "first",
            "tries": 3} in events


def test_a_run_with_demonstrations_resumes_to_the_numbers_of_one_that_never_stopped(pick, tmp_path):
    cfg = _cfg(max_episodes=8)
    whole = Trainer(pick, cfg, RunDir.open(tmp_path / "whole", identity(), resume=False))
    try:
        want = whole.run()
    finally:
        whole.close()
    tr = Trainer(pick, cfg, RunDir.open(tmp_path / "cut", identity(), resume=False), _stop_at(4))
    try:
        assert tr.run().interrupted
    finally:
        tr.close()
    tr = Trainer(pick, cfg, RunDir.open(tmp_path / "cut", identity(), resume=True))
    try:
        tr.resume()
        rest = tr.run()
    finally:
        tr.close()
    assert numbers(rest.metrics) == numbers(want.metrics)


def test_each_stage_trains_on_its_own_demonstrations(pick, tmp_path):
    import dataclasses

    easy = dataclasses.replace(pick, stage_deltas=(0.0,) * 4)  # every evaluation passes its stage
    tr = Trainer(easy, _cfg(max_episodes=6, demo_stages="each"),
                 RunDir.open(tmp_path / "run", identity(), resume=False))
    try:
        assert sorted(tr._demo_sets) == [0, 1, 2, 3] and tr.demos is tr._demo_sets[0]
        walls = record_demonstrations(pick, 3, seed=4, stage=1, obstacles=True)
        np.testing.assert_array_equal(tr._demo_sets[1].g[:3, 0], walls["g"][:, 0])
        result = tr.run()
        assert [s.to_stage for s in result.shifts] == [1, 2]
        assert tr.demos is tr._demo_sets[2]
        batch = tr._batch()
        obs2, obs0 = (tr._demo_sets[k].obs.reshape(-1, 25) for k in (2, 0))
        assert all((obs2 == o).all(1).any() for o in batch.o[-8:])  # the low wall's demonstrations
        assert not any((obs0 == o).all(1).any() for o in batch.o[-8:])
    finally:
        tr.close()
    back = Trainer(easy, _cfg(max_episodes=6, demo_stages="each"),
                   RunDir.open(tmp_path / "run", identity(), resume=True))
    try:
        back.resume()
        assert back.state.stage == 2 and back.demos is back._demo_sets[2]
    finally:
        back.close()
    events = [e for e in RunDir.open(tmp_path / "run", identity(), resume=True).read_events()
              if e["event"] == "demonstrations"]
    assert len(events) == 1 and events[0]["demo_stages"] == "each" and events[0]["tries"] >= 12  # 3 on each of 4 stages


def test_demonstrations_need_a_cube_and_free_fingers_and_a_smaller_share_of_the_batch():
    with pytest.raises(ValueError, match=r"demo_episodes: .* push .*has none"):
        Trainer(curriculum_task(PUSH), _cfg(max_episodes=1))
    with pytest.raises(ValueError, match=r"demo_batch_size \(32; .*\) must be smaller than batch_size \(32\)"):
        TrainConfig(demo_episodes=10, demo_batch_size=32, batch_size=32)
    TrainConfig(demo_batch_size=512)  # without demonstrations the share is not used

    assert demo_batch(TrainConfig(demo_episodes=10)) == 32  # the baselines' 1/8 of the batch
    assert demo_batch(TrainConfig(demo_episodes=10, batch_size=4)) == 1
    with pytest.raises(ValueError, match=r"demo_batch_size \(1; None is an eighth of batch_size\) must be smaller"):
        TrainConfig(demo_episodes=10, batch_size=1)
    assert demo_batch(TrainConfig(demo_episodes=10, method="cher")) == 8  # an eighth of cher_selected (64)
