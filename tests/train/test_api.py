"""The documented Python API (the README's example, run as written), TensorBoard's tags, and
evaluate's video, progress and summary line."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

import coher_kit
from coher_kit.cli import app
from coher_kit.train.commands import summary_line

ROOT = Path(__file__).resolve().parents[2]
REACH = ROOT / "curricula" / "reach_wall.yaml"
TINY = Path(__file__).parent / "fixtures" / "tiny.yaml"


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    """A folder like the README's: curricula/ and runs/reach_wall-coher-s0 (a tiny trained run)."""
    d = tmp_path_factory.mktemp("api")
    (d / "curricula").symlink_to(ROOT / "curricula")
    r = CliRunner().invoke(app, ["train", str(REACH), "--config", str(TINY), "--no-progress", "--max-episodes", "4",
                                 "--run-dir", str(d / "runs" / "reach_wall-coher-s0")])
    assert r.exit_code == 0, r.output
    return d


def test_the_readme_example_runs_as_written(workdir):
    readme = (ROOT / "README.md").read_text()
    section = readme.split("## Python API", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    assert "coher_kit.make_env(" in code and "coher_kit.load_policy(" in code
    p = subprocess.run([sys.executable, "-c", code], cwd=workdir, capture_output=True, text=True, timeout=300,
                       env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert p.returncode == 0, p.stderr
    assert re.fullmatch(r"success: [01]\.0\n", p.stdout), p.stdout


def test_one_load_policy(workdir):
    from coher_kit.preview import policy as preview_policy
    from coher_kit.train import api as train_api
    from coher_kit.train.policy import load_policy

    assert coher_kit.load_policy is load_policy is preview_policy.load_policy
    assert not hasattr(train_api, "load_policy") or train_api.load_policy is load_policy
    policy = coher_kit.load_policy(workdir / "runs" / "reach_wall-coher-s0", "best")
    env = coher_kit.make_env(REACH, stage="wall")
    obs, _ = env.reset(seed=0)
    a = policy.act(obs)
    assert a.shape == (4,) and (abs(a) <= 1).all() and env.stage == 1


def test_tensorboard_calls_test_success_so(workdir):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(workdir / "runs" / "reach_wall-coher-s0" / "tb"))
    acc.Reload()
    tags = acc.Tags()["scalars"]
    assert "test/success" in tags and "train/success" not in tags and "train/critic_loss" in tags


def test_evaluate_video_films_a_few_episodes_with_a_summary_line(workdir, tmp_path):
    import imageio.v2 as imageio

    run = workdir / "runs" / "reach_wall-coher-s0"
    video = tmp_path / "v.mp4"
    r = CliRunner().invoke(app, ["evaluate", str(run), "--episodes", "4", "--video", str(video), "--video-episodes", "2",
                                 "--stage", "open"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)  # stdout stays one JSON line for tools
    assert out["episodes"] == 4 and out["video_episodes"] == 2 and out["stage"] == 0
    assert imageio.get_reader(video).count_frames() == 2 * 50
    k = round(out["success"] * 4)
    assert r.stderr.strip().splitlines()[-1] == (f"{run}: {out['policy']} succeeded in {k}/4 episodes "
                                                 f"({out['success']:.0%}) on stage 0 'open'; video of the first 2 in {video}")


def test_evaluate_default_films_three_and_shows_progress():
    from coher_kit.train.commands import _EpisodeBar

    seen = []
    with _EpisodeBar(True, "evaluate") as bar:
        for k in range(1, 4):
            bar(k, 3)
            seen.append(bar.progress.tasks[0].completed)
    assert seen == [1, 2, 3]
    r = CliRunner().invoke(app, ["evaluate", "--help"], env={"COLUMNS": "200"})
    assert re.search(r"--video-episodes K .*\[default: 3; x>=1\]", " ".join(r.output.split()))


class _Scripted:
    """A stand-in policy with known behaviour: carry the cube to the goal, or stay still."""

    def __init__(self, carry: bool):
        self.carry, self.stage, self.source = carry, 0, Path("policy_scripted.pt")

    def act(self, obs):
        o = obs["observation"]
        if not self.carry:
            return np.array([0.0, 0.0, 0.0, -1.0])
        return np.append(np.clip((obs["desired_goal"] - o[3:6]) * 10.0, -1.0, 1.0), -1.0)


@pytest.fixture(scope="module")
def pick_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("pick") / "run"
    r = CliRunner().invoke(app, ["train", str(ROOT / "curricula" / "pick_and_place.yaml"), "--config", str(TINY),
                                 "--no-progress", "--max-episodes", "2", "--set", "demo_episodes=2", "--run-dir", str(d)])
    assert r.exit_code == 0, r.output
    assert "(recipe fast, seed 0, 2 demonstrations per stage, device cpu)" in r.output
    config = yaml.safe_load((d / "config.yaml").read_text())
    assert config["coher_hgg_stages"] == [] and config["demo_stages"] == "each"  # the recipe's pick-and-place values
    assert config["demo_episodes"] == 2  # then --set
    return d


def _script(name):
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class _Constant:
    """A policy that plays one action whatever it sees."""

    def __init__(self, action):
        self.action, self.stage, self.source = np.asarray(action, dtype=float), 0, Path("policy_constant.pt")

    def act(self, obs):
        return self.action


def test_wall_failures_tells_a_cube_left_behind_from_a_hand_on_the_wall(pick_run, monkeypatch, capsys):
    """scripts/wall_failures.py: a policy that keeps still fails with the cube short of the low wall
    and no contact; one that drives the hand along -y (the gripper starts 0.16 m up, under the
    0.3 m low wall's top) runs into the low wall in every episode. Both robots' geoms are found."""
    from coher_kit.sim.env import StageEnv

    script = _script("wall_failures")
    outcomes = {}
    for name, action in (("still", [0.0, 0.0, 0.0, -1.0]), ("into_wall", [0.0, -1.0, 0.0, -1.0])):
        monkeypatch.setattr(script, "load_policy", lambda root, which, a=action: _Constant(a))
        assert script.main([str(pick_run), "--stage", "3", "--wall", "obstacle1", "--episodes", "6"]) == 0
        outcomes[name] = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    still, into = outcomes["still"], outcomes["into_wall"]
    assert still["goals_behind"]["episodes"] + still["goals_elsewhere"]["episodes"] == 6
    assert still["failures"] == 6 and still["failures_cube_not_past_cross"] == 6 and still["failures_robot_on_wall"] == 0
    assert into["failures"] == 6 and into["failures_robot_on_wall"] == 6
    assert script.main([str(pick_run), "--wall", "obstacle9"]) == 2
    assert capsys.readouterr().err.strip() == "error: --wall: no geom 'obstacle9' on stage 3"
    assert script.main([str(pick_run), "--stage", "7"]) == 2
    assert capsys.readouterr().err.startswith("error: --stage: no stage '7'")
    for file, prefix in (("pick_and_place.yaml", "robot0:"), ("panda_pick_and_place.yaml", "panda0_")):
        env = StageEnv(ROOT / "curricula" / file, stage=0)
        try:
            bodies = {env.model.body(env.model.geom_bodyid[g]).name for g in script.robot_geoms(env.model)}
        finally:
            env.close()
        assert any(b.startswith(prefix) and "finger" in b for b in bodies)
        assert not bodies & {"object0", "table0", "world"}


def _last_layer(state: dict) -> tuple[str, str]:
    last = max(int(k.split(".")[1]) for k in state if k.endswith(".weight"))
    return f"net.{last}.weight", f"net.{last}.bias"


def test_critic_ratings_rates_every_actor_with_every_critic(pick_run, tmp_path, capsys):
    """scripts/critic_ratings.py on checkpoints made to be known: 'still' has an actor whose last
    layer is zero (every action 0: the cube never moves, so every step's reward is -1) and a
    critic that says -7 everywhere; 'low' a critic that says -700, clipped to the return range's
    floor, -1 / (1 - gamma) = -50; 'shifted' is checkpoint 2 with its normaliser's mean moved, so
    its networks see other inputs. The trained critic's ratings are recomputed here on the still
    actor's own states, each network with its own checkpoint's normaliser."""
    import shutil

    import torch

    script = _script("critic_ratings")
    run = tmp_path / "run"
    shutil.copytree(pick_run, run)
    src = torch.load(run / "checkpoints" / "ckpt_000000002" / "state.pt", weights_only=False)
    for name, critic_bias, still in (("still", -7.0, True), ("low", -700.0, False), ("shifted", None, False)):
        state = {**src, "agent": {k: dict(v) if isinstance(v, dict) else v for k, v in src["agent"].items()}}
        if critic_bias is not None:
            w, b = _last_layer(state["agent"]["critic"])
            state["agent"]["critic"][w] = torch.zeros_like(state["agent"]["critic"][w])
            state["agent"]["critic"][b] = torch.full_like(state["agent"]["critic"][b], critic_bias)
        if still:
            w, b = _last_layer(state["agent"]["actor"])
            state["agent"]["actor"][w] = torch.zeros_like(state["agent"]["actor"][w])
            state["agent"]["actor"][b] = torch.zeros_like(state["agent"]["actor"][b])
        if name == "shifted":  # the mean moved by 0.5 in every input, the variance kept
            norm = dict(state["agent"]["normalizer"])
            n, mean = norm["count"], norm["sum"] / norm["count"]
            norm["sum"], norm["sumsq"] = norm["sum"] + 0.5 * n, norm["sumsq"] + n * ((mean + 0.5) ** 2 - mean**2)
            state["agent"]["normalizer"] = norm
        (run / "checkpoints" / name).mkdir()
        torch.save(state, run / "checkpoints" / name / "state.pt")
    args = [str(run), "--checkpoints", "2,still,low,shifted", "--stage", "0", "--episodes", "2", "--steps", "10"]
    assert script.main(args) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert list(out["actors"]) == ["2", "still", "low", "shifted"] and out["steps"] == 10
    for row in out["actors"].values():
        assert row["critics"]["still"] == {"2": -7.0, "still": -7.0, "low": -7.0, "shifted": -7.0}
        assert row["critics"]["low"] == {"2": -50.0, "still": -50.0, "low": -50.0, "shifted": -50.0}
    still = out["actors"]["still"]
    expect = script.discounted_from_each_step(-np.ones(100), 0.98)[:10].mean()  # 100 steps, gamma 0.98
    assert still["success"] == 0.0 and still["observed_return"] == pytest.approx(expect, rel=1e-12)
    # the still actor's states, played again: the same seeded tasks, action 0 throughout
    agents = {n: script.load_agent(run / "checkpoints" / f)[0]
              for n, f in (("2", "ckpt_000000002"), ("shifted", "shifted"))}
    env = script.run_stage_env(run, 0)
    states = []
    for k in range(2):
        obs, _ = env.reset(seed=777 if k == 0 else None)
        o, g = [], []
        for _ in range(100):
            o.append(obs["observation"])
            g.append(obs["desired_goal"])
            obs, *_ = env.step(np.zeros(4, np.float32))
        states.append((np.array(o[:10]), np.array(g[:10])))
    env.close()
    with torch.no_grad():
        for c in ("2", "shifted"):
            critic = agents[c]
            for a, actions in (("still", lambda o, g: np.zeros((len(o), 4), np.float32)),
                               ("2", agents["2"].act), ("shifted", agents["shifted"].act)):
                want = np.mean([critic.critic(critic._input(o, g), torch.as_tensor(actions(o, g))).clamp(-50, 0).mean().item()
                                for o, g in states])
                assert still["critics"][c][a] == pytest.approx(want, rel=1e-6), (c, a)
    assert still["critics"]["2"]["2"] != still["critics"]["shifted"]["2"]  # the normalisers matter
    np.testing.assert_allclose(script.discounted_from_each_step(np.array([-1.0, -1.0, 0.0]), 0.5), [-1.5, -1.0, 0.0])
    assert script.main([str(run), "--checkpoints", "5"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"error: --checkpoints: no checkpoint '5' in {run / 'checkpoints'} (there: ckpt_000000000, ")
    assert script.main([str(run), "--checkpoints", "2,still,2"]) == 2
    assert capsys.readouterr().err.strip() == "error: --checkpoints: '2' is named twice"
    assert script.main([str(run), "--checkpoints", "2", "--stage", "9"]) == 2
    assert capsys.readouterr().err.startswith("error: --stage: no stage '9'")


def test_evaluate_splits_table_and_air_goals_and_counts_lifts(pick_run, monkeypatch):
    from coher_kit.train import api

    monkeypatch.setattr(api, "load_policy", lambda root, which: _Scripted(carry=True))
    held = api.evaluate_run(pick_run, stage=0, episodes=16, seed=5, start="grasped")
    table, air = held["goals"]["table"], held["goals"]["air"]
    assert table["episodes"] + air["episodes"] == 16 and table["episodes"] > 0 and air["episodes"] > 0
    assert held["start"] == "grasped" and held["success"] >= 0.8 and air["success"] >= 0.8
    assert held["cube_lifted"] > 0  # the air goals more than 5 cm up were reached by lifting
    monkeypatch.setattr(api, "load_policy", lambda root, which: _Scripted(carry=False))
    still = api.evaluate_run(pick_run, stage=0, episodes=16, seed=5)
    assert "start" not in still and still["cube_lifted"] == 0.0 and still["goals"]["air"]["success"] == 0.0
    # the same seed draws the same tasks whatever the policy: the split is the tasks', not the outcome's
    assert still["goals"]["air"]["episodes"] == air["episodes"]
    line = summary_line(held)
    assert line.endswith(f"air goals {air['success']:.0%} of {air['episodes']}; cube lifted > 5 cm in "
                         f"{held['cube_lifted']:.0%} (started grasped)"), line


def test_evaluate_refuses_a_grasped_start_where_the_fingers_are_blocked(workdir):
    r = CliRunner().invoke(app, ["evaluate", str(workdir / "runs" / "reach_wall-coher-s0"), "--start", "grasped",
                                 "--episodes", "1"])
    assert r.exit_code == 2 and r.stdout == ""
    assert r.stderr.strip() == ("error: coher-kit evaluate: Invalid value for '--start': a grasped start needs a "
                                "pick_and_place curriculum; this run's task is 'reach' (its fingers are blocked) "
                                "(see 'coher-kit evaluate --help')"), r.stderr


def test_evaluate_on_the_other_robot_shows_the_policy_its_own_frame(pick_run, monkeypatch):
    """A Fetch-trained policy on the Panda curriculum observes the Fetch world frame: the Panda's
    gripper start (table frame) appears where Fetch's world puts that point."""
    from coher_kit.curriculum.loader import load_curriculum
    from coher_kit.frames import table_to_world
    from coher_kit.train import api

    seen = []

    class Recorder(_Scripted):
        def act(self, obs):
            seen.append(obs)
            return super().act(obs)

    monkeypatch.setattr(api, "load_policy", lambda root, which: Recorder(carry=False))
    panda = ROOT / "curricula" / "panda_pick_and_place.yaml"
    out = api.evaluate_run(pick_run, stage=0, episodes=1, seed=0, on=panda)
    start = load_curriculum(panda).gripper.start_m
    np.testing.assert_allclose(seen[0]["observation"][:3], table_to_world(start, "fetch"), atol=0.02)
    np.testing.assert_allclose(out["frame_shift_m"], [0.9, 0.75, 0.4])
    assert out["robot"] == "panda" and out["on"] == str(panda)
    # the relative positions are the env's own
    o = seen[0]["observation"]
    np.testing.assert_allclose(o[6:9], o[3:6] - o[0:3], atol=1e-9)
    r = CliRunner().invoke(app, ["evaluate", str(pick_run), "--on", str(ROOT / "curricula" / "push.yaml"),
                                 "--episodes", "1"])
    assert r.exit_code == 2 and "a push curriculum; the run trained pick_and_place" in r.stderr
