"""StageVecEnv: threads give exactly what the envs give one by one."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from coher_kit.curriculum.loader import load_curriculum
from coher_kit.sim.env import StageEnv
from coher_kit.sim.vector import StageVecEnv

REPO = Path(__file__).resolve().parents[2]
PUSH = REPO / "curricula" / "push.yaml"


def test_threads_match_single_envs():
    cur = load_curriculum(PUSH)
    acts = np.random.default_rng(0).uniform(-1, 1, (12, 3, 4))
    with StageVecEnv(cur, 3, stage=2, workers=2) as vec:
        obs, infos = vec.reset(seed=10)
        assert obs["observation"].shape == (3, 25) and len(infos) == 3
        traj = [obs["observation"]]
        for a in acts:
            obs, rew, term, trunc, infos = vec.step(a)
            traj.append(obs["observation"])
        assert rew.shape == (3,) and rew.dtype == np.float32 and not term.any()
    single = []
    for i in range(3):
        env = StageEnv(cur, stage=2)
        seq = [env.reset(seed=10 + i)[0]["observation"]]
        seq += [env.step(a[i])[0]["observation"] for a in acts]
        single.append(np.array(seq))
    np.testing.assert_array_equal(np.stack(traj, axis=1), np.stack(single))
    assert not np.array_equal(single[0], single[1])  # different seeds, different tasks


def test_stage_switch_truncation_and_errors():
    cur = load_curriculum(REPO / "curricula" / "reach_wall.yaml")
    vec = StageVecEnv(cur, 2)
    assert vec.num_stages == 2 and vec.stage == 0
    vec.set_stage(1)
    assert [e.stage for e in vec.envs] == [1, 1]
    # each env has its own models: rendering or set-up in one never leaks into another
    assert vec.envs[0].model is not vec.envs[1].model
    vec.reset(seed=0, options=[{"goal": [1.3, 0.95, 0.55]}, None])
    assert vec.envs[0].goal.tolist() == [1.3, 0.95, 0.55]
    for t in range(cur.episode_steps):
        _, _, _, trunc, _ = vec.step(np.zeros((2, 4)))
    assert trunc.all()
    with pytest.raises(ValueError, match=r"actions must have shape \(2, 4\)"):
        vec.step(np.zeros(4))
    with pytest.raises(ValueError, match="one seed and one options entry per env"):
        vec.reset(seed=[1, 2, 3])
    r = vec.compute_reward(np.zeros((5, 3)), np.full((5, 3), 0.01), {})
    assert r.shape == (5,) and (r == 0).all()
    vec.close()
    with pytest.raises(ValueError, match="num_envs must be a positive integer"):
        StageVecEnv(cur, 0)
