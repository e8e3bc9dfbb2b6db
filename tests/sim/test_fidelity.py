"""Step-by-step agreement with gymnasium-robotics' own FetchPush-v4 / FetchPickAndPlace-v4 / FetchReach-v4.

Our no-obstacle stage is a Curriculum with the reference's sampling ranges and set-up target; the
cube position and goal are forced through reset options to the reference's samples, and both envs
get the same actions (a noisy scripted reach-and-push, so the cube is touched and moved).

Tolerance: 1e-9 absolute on the observation. Both envs run the same MuJoCo build on the same model
values with the same operation order, so they agree to the last bit or within a few ulp (4e-16
measured here): we compute the cube's Euler angles with math.atan2 instead of numpy and update
kinematics with mj_kinematics + mj_comPos instead of a full mj_forward after blocking the fingers.
1e-9 m leaves room for libm/BLAS differences on other machines while any real semantic difference
(a scale, a frame, a substep, an ordering) shows up at 1e-4 or more within a step or two.
Rewards and success flags must be equal.
"""

from __future__ import annotations

import numpy as np
import pytest

from coher_kit.curriculum.models import Curriculum
from coher_kit.sim.env import StageEnv
from coher_kit.sim.reference import make_reference, reference_regions

ATOL = 1e-9
EPISODES, STEPS = 3, 50


@pytest.mark.parametrize(
    "env_id, task", [("FetchPush-v4", "push"), ("FetchPickAndPlace-v4", "pick_and_place"), ("FetchReach-v4", "reach")]
)
def test_matches_gymnasium_robotics_step_by_step(env_id, task):
    ref = make_reference(env_id)
    ours = StageEnv(Curriculum.model_validate(reference_regions(ref, task)))
    np.testing.assert_allclose(ours.initial_gripper_xpos, ref.initial_gripper_xpos, atol=ATOL, rtol=0)
    rng = np.random.default_rng(7)
    moved = 0.0
    successes = 0
    for ep in range(EPISODES):
        o_ref, _ = ref.reset(seed=ep)
        options = {"goal": ref.goal.copy()}
        if ref.has_object:
            options["object_pos"] = o_ref["observation"][3:5].copy()
        o, _ = ours.reset(seed=ep, options=options)
        for key in o:
            np.testing.assert_allclose(o[key], o_ref[key], atol=ATOL, rtol=0, err_msg=f"reset {key}")
        start = o["achieved_goal"].copy()
        for t in range(STEPS):
            x = o_ref["observation"]
            # go to the cube for half the episode, then towards the goal, with noise
            target = x[3:6] if (ref.has_object and t < STEPS // 2) else o_ref["desired_goal"]
            a = np.r_[10.0 * (target - x[:3]), rng.uniform(-1, 1)] + rng.normal(0, 0.3, 4)
            a = np.clip(a, -1, 1).astype(np.float32)
            o_ref, r_ref, term_ref, _, i_ref = ref.step(a)
            o, r, term, _, i = ours.step(a)
            for key in o:
                np.testing.assert_allclose(o[key], o_ref[key], atol=ATOL, rtol=0, err_msg=f"ep {ep} step {t} {key}")
            assert r == r_ref and i["is_success"] == i_ref["is_success"] and term == term_ref
            successes += int(i["is_success"])
        moved = max(moved, float(np.linalg.norm(o["achieved_goal"] - start)))
    assert moved > 0.05  # the cube (or gripper, for reach) really moved: contacts were compared
    if task == "reach":
        assert successes > 0  # both success branches compared
