"""gymnasium-robotics' own Fetch envs, runnable under mujoco 4: the reference that the fidelity tests
and `benchmarks/bench_env.py` compare the Stage env with.

gymnasium-robotics 1.4.2 compares `model.jnt_type[j]` (a numpy int) with mujoco enums, which is
False under mujoco >= 3.12 (fixed upstream in Gymnasium-Robotics PR #330, not released). We
re-execute its `utils/mujoco_utils.py` with the joint type cast to `int`, in place, once.
"""

from __future__ import annotations

import importlib.util
import warnings

import numpy as np

_PATCHED = False
BUG = "joint_type = model.jnt_type[joint_id]"
FIX = "joint_type = int(model.jnt_type[joint_id])"


def patch_mujoco_utils() -> None:
    global _PATCHED
    if _PATCHED:
        return
    from gymnasium_robotics.utils import mujoco_utils

    src = open(importlib.util.find_spec("gymnasium_robotics.utils.mujoco_utils").origin).read()
    assert BUG in src, "gymnasium-robotics changed; the patch is no longer needed or must be updated"
    exec(compile(src.replace(BUG, FIX), mujoco_utils.__file__, "exec"), mujoco_utils.__dict__)
    _PATCHED = True


def make_reference(env_id: str):
    """The unwrapped gymnasium-robotics env (e.g. 'FetchPush-v4'), no TimeLimit."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import gymnasium
        import gymnasium_robotics

        gymnasium.register_envs(gymnasium_robotics)
        patch_mujoco_utils()
        return gymnasium.make(env_id).unwrapped


def reference_regions(ref, task: str) -> dict:
    """Curriculum fields reproducing the reference env's sampling ranges (table frame)."""
    from coher_kit.frames import fetch_world_to_table

    grip = fetch_world_to_table(ref.initial_gripper_xpos)
    # The set-up mocap target, exactly: grip site at the initial joints + Fetch's offset.
    start = fetch_world_to_table(_setup_target(ref))
    r = ref.target_range
    goal = {"x_m": [grip[0] - r, grip[0] + r], "y_m": [grip[1] - r, grip[1] + r]}
    air = {"air_probability": 0.5, "air_height_m": [0.0, 0.45]} if ref.target_in_the_air else {}
    obj = {"x_m": [grip[0] - ref.obj_range, grip[0] + ref.obj_range], "y_m": [grip[1] - ref.obj_range, grip[1] + ref.obj_range]}
    if task == "reach":  # 3-D goal box around the gripper, no cube
        goal["z_m"] = [grip[2] - r, grip[2] + r]
    doc = {
        "name": f"reference_{task}",
        "task": task,
        "episode_steps": 50,
        "distance_threshold_m": float(ref.distance_threshold),
        "object": {"half_size_m": 0.025, "mass_kg": 2.0, "region": obj},
        "goal": {"region": goal, **air},
        "gripper": {"start_m": [float(v) for v in start]},
        "stages": [{"name": "open", "delta": 0.9, "obstacles": []}],
    }
    if task == "reach":
        del doc["object"]
    return doc


def _setup_target(ref) -> np.ndarray:
    import mujoco

    m = ref.model
    d = mujoco.MjData(m)
    slides = {"robot0:slide0": 0.4049 if not ref.has_object else 0.405, "robot0:slide1": 0.48, "robot0:slide2": 0.0}
    for name, value in slides.items():
        d.qpos[m.jnt_qposadr[m.joint(name).id]] = value
    if ref.has_object:
        adr = m.jnt_qposadr[m.joint("object0:joint").id]
        d.qpos[adr : adr + 7] = [1.25, 0.53, 0.4, 1.0, 0.0, 0.0, 0.0]
    mujoco.mj_forward(m, d)
    return np.array([-0.498, 0.005, -0.431 + ref.gripper_extra_height]) + d.site_xpos[m.site("robot0:grip").id]
