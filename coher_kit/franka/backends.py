"""Backends that execute adapter commands: franky (a real Franka) and our MuJoCo env (simulation).

`FrankyBackend` imports franky (PyPI `franky-control`) only when constructed; nothing else in
coher-kit needs it. `EnvBackend` drives a `coher_kit.sim.env.StageEnv`: it turns the absolute
base-frame target back into the Fetch action that moves the simulated gripper there, so a policy
loop through the adapter runs end to end without a robot.
"""

from __future__ import annotations

import numpy as np

from coher_kit.franka.adapter import Command, CommandAdapter

FRANKY_HINT = (
    "the franky backend needs the 'franky' package: pip install franky-control (a real-time kernel "
    "and a Franka robot are needed to use it)"
)
# Franka Hand: 0.08 m maximum opening; grasp with franky's "unknown width" idiom (width 0, wide epsilon).
OPEN_SPEED_M_S = 0.05
GRASP_SPEED_M_S = 0.05
GRASP_FORCE_N = 20.0
DYNAMICS_FACTOR = 0.05  # start slow: 5 % of the robot's velocity, acceleration and jerk limits


def import_franky():
    """The franky module, or ImportError with the install hint."""
    try:
        import franky
    except ImportError as e:
        raise ImportError(FRANKY_HINT) from e
    return franky


class FrankyBackend:
    """A real Franka through franky: absolute Cartesian targets in the base frame, Franka Hand gripper.

    The orientation is kept at the current end-effector orientation (the Fetch policy never turns
    the gripper). `gripper_position_m` is franky's end-effector pose, i.e. the TCP configured on
    the robot (with the Franka Hand: between the fingertips), base frame, metres.
    """

    def __init__(self, host: str, dynamics_factor: float = DYNAMICS_FACTOR, asynchronous: bool = True, _franky=None):
        self.franky = _franky if _franky is not None else import_franky()
        self.robot = self.franky.Robot(host)
        self.robot.relative_dynamics_factor = dynamics_factor
        self.gripper = self.franky.Gripper(host)
        self.asynchronous = asynchronous

    def _pose(self):
        return self.robot.current_cartesian_state.pose.end_effector_pose

    def gripper_position_m(self) -> np.ndarray:
        return np.asarray(self._pose().translation, dtype=float)

    def apply(self, command: Command) -> None:
        f = self.franky
        target = f.Affine(command.target_m.tolist(), self._pose().quaternion)
        # A new asynchronous motion replaces the one in progress: the robot follows the latest target.
        self.robot.move(f.CartesianMotion(target, f.ReferenceType.Absolute), asynchronous=self.asynchronous)
        if command.gripper_changed:
            if command.gripper == "clamp":
                self.gripper.grasp_async(0.0, GRASP_SPEED_M_S, GRASP_FORCE_N, epsilon_outer=1.0)
            else:
                self.gripper.open_async(OPEN_SPEED_M_S)


class EnvBackend:
    """Our MuJoCo env as a backend: base-frame targets -> Fetch actions, one env step per command.

    The grip site of the simulated Fetch gripper plays the TCP. A target farther than one action
    step (0.05 m per axis) is approached by a full step, as the env cannot move further in 0.04 s.
    The latest observation, reward and info are kept for the policy loop.
    """

    def __init__(self, env, adapter: CommandAdapter):
        from coher_kit.sim.env import ACTION_SCALE_M as env_scale

        self.env, self.adapter, self.env_scale_m = env, adapter, env_scale
        self.obs, self.reward, self.terminated, self.truncated, self.info = None, None, False, False, {}
        self.last_action: np.ndarray | None = None

    def reset(self, **kw):
        self.obs, self.info = self.env.reset(**kw)
        self.terminated = self.truncated = False
        self.adapter.reset()
        return self.obs, self.info

    def gripper_position_m(self) -> np.ndarray:
        return self.adapter.policy_to_base(self.obs["observation"][:3])

    def apply(self, command: Command) -> None:
        grip_world = self.obs["observation"][:3]
        target_world = self.adapter.base_to_policy(command.target_m)
        xyz = np.clip((target_world - grip_world) / self.env_scale_m, -1.0, 1.0)
        fingers = -1.0 if command.gripper == "clamp" else 1.0
        self.last_action = np.array([*xyz, fingers], dtype=np.float32)
        self.obs, self.reward, self.terminated, self.truncated, self.info = self.env.step(self.last_action)
