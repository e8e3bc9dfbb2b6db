"""The env as other libraries expect it: Stable-Baselines3's checker, gymnasium.make without
importing coher_kit first, stages by name."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from coher_kit.sim.compiler import CompileError
from coher_kit.sim.env import StageEnv

REPO = Path(__file__).resolve().parents[2]
PUSH = REPO / "curricula" / "push.yaml"
REACH = REPO / "curricula" / "reach_wall.yaml"


@pytest.mark.filterwarnings("ignore:.*infinity", "ignore:.*spec", "ignore:.*symmetric")
def test_stable_baselines3_check_env_passes():
    from stable_baselines3.common.env_checker import check_env

    env = StageEnv(PUSH, stage=1)
    check_env(env, warn=True)  # raises AssertionError on a reward that is not a Python float
    env.reset(seed=0)
    _, reward, _, _, _ = env.step(np.zeros(4, dtype=np.float32))
    assert type(reward) is float


def test_gymnasium_make_works_in_a_fresh_interpreter():
    # gymnasium >= 1.0 loads no plugins at import: the id names the module that registers it
    code = (
        "import gymnasium as gym\n"
        f"env = gym.make('coher_kit:coher_kit/Stage-v0', curriculum={str(REACH)!r}, stage='wall')\n"
        "obs, _ = env.reset(seed=0)\n"
        "print(env.unwrapped.stage, obs['observation'].shape)\n"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=120)
    assert p.returncode == 0, p.stderr
    assert p.stdout == "1 (10,)\n"
    # and by its plain id once the package is imported (gymnasium's own convention)
    code = ("import gymnasium as gym, coher_kit\n"
            f"print(gym.make('coher_kit/Stage-v0', curriculum={str(REACH)!r}).unwrapped.stage)\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=120)
    assert p.returncode == 0 and p.stdout == "0\n", p.stderr


def test_a_stage_is_picked_by_name_or_number():
    env = StageEnv(PUSH, stage="open_table")
    assert env.stage == 0
    env.set_stage("2")
    assert env.stage == 2
    env.set_stage(env.curriculum.stages[3].name)
    assert env.stage == 3
    with pytest.raises(CompileError, match=r"no stage 'closed_table' in curriculum 'push' \(stages: 0 open_table, 1 "):
        env.set_stage("closed_table")
    assert env.stage == 3
