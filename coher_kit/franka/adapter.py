"""Sim-to-real command adapter: a Fetch-style policy action -> what a Franka Cartesian controller takes.

The policy was trained in its scene's world frame (coher_kit.sim.env: the Fetch world, or the
Panda base frame of a `robot: panda` curriculum; `policy_origin_m` says which): action (dx, dy, dz, g) in
[-1, 1], the gripper moving by (dx, dy, dz) * 0.05 m from where it is, g > 0 opening and g < 0
closing the fingers. The paper sent such relative motions to a real Franka and thresholded the
gripper value into clamp/release (threshold not published). Here:

* the displacement is rotated into the Franka base frame (the Fetch world axes are the table
  axes; `Mounting` says how the base is turned against them) and added to the MEASURED gripper
  position: an absolute target (franky's relative motions are in the end-effector frame, so a
  base-frame delta must go as an absolute pose: translation composed on the left);
* the target is clamped into a workspace box (base frame) and into the Panda's reach sphere;
* the gripper value goes through a hysteresis latch: clamp below `close_below`, release above
  `open_above`, unchanged in between, so a policy hovering around 0 does not chatter the fingers.

Backends (coher_kit.franka.backends) execute a `Command`: franky for the real robot, and our
MuJoCo env, which tests the whole chain in simulation.
"""

from __future__ import annotations

import dataclasses
from typing import Literal, Protocol

import numpy as np

from coher_kit.frames import FETCH_WORLD_FROM_TABLE_M, world_from_table_m
from coher_kit.franka.layout import PANDA_REACH_M, PANDA_SHOULDER_BASE_M, LayoutDoc, box_corners
from coher_kit.franka.mounting import DEFAULT_MOUNTING, Mounting

ACTION_SCALE_M = 0.05  # Fetch: at most 5 cm per step along each axis
# Not published by the paper; a symmetric dead band around 0 of the tanh gripper output.
CLOSE_BELOW = -0.25
OPEN_ABOVE = 0.25
# Default workspace: over the table top, from 1 cm (fingertips clear of the table) to 0.6 m above it
# (above the 0.475 m of the highest lifted goal); and 5 cm inside the Panda's reach.
Z_MIN_ABOVE_TABLE_M = 0.01
Z_MAX_ABOVE_TABLE_M = 0.60
REACH_MARGIN_M = 0.05

GripperCommand = Literal["clamp", "release"]
ERR_ACTION = "action must be 4 finite numbers (dx, dy, dz, gripper); got shape {shape}"
ERR_LATCH = "close_below ({lo}) must be below open_above ({hi})"


@dataclasses.dataclass(frozen=True)
class Workspace:
    """Where targets may go: a box in the base frame (metres) and a reach sphere around the shoulder."""

    low_m: tuple[float, float, float]
    high_m: tuple[float, float, float]
    reach_m: float | None = PANDA_REACH_M - REACH_MARGIN_M
    reach_centre_m: tuple[float, float, float] = PANDA_SHOULDER_BASE_M

    def clamp(self, p_m) -> tuple[np.ndarray, bool]:
        """The nearest allowed point to p (base frame) and whether it had to move."""
        p = np.asarray(p_m, dtype=float)
        q = np.clip(p, self.low_m, self.high_m)
        if self.reach_m is not None:
            c = np.asarray(self.reach_centre_m)
            r = np.linalg.norm(q - c)
            if r > self.reach_m:
                # Pull back towards the shoulder, then keep the box (the two sets overlap over the table).
                q = np.clip(c + (q - c) * (self.reach_m / r), self.low_m, self.high_m)
        return q, bool(np.any(np.abs(q - p) > 1e-12))

    @classmethod
    def over_table(
        cls, doc: LayoutDoc, z_min_m: float = Z_MIN_ABOVE_TABLE_M, z_max_m: float = Z_MAX_ABOVE_TABLE_M
    ) -> Workspace:
        """The table's footprint (axis-aligned in the base frame) between two heights above its top."""
        t = doc.table
        top = doc.table_top_z_m
        corners = box_corners(np.asarray(t.center_m), np.asarray(t.size_m), t.yaw_deg)
        lo, hi = corners.min(axis=0), corners.max(axis=0)
        return cls(low_m=(lo[0], lo[1], top + z_min_m), high_m=(hi[0], hi[1], top + z_max_m))


class GripperLatch:
    """Threshold with hysteresis: clamp when g < close_below, release when g > open_above."""

    def __init__(
        self, close_below: float = CLOSE_BELOW, open_above: float = OPEN_ABOVE, initial: GripperCommand = "release"
    ):
        if not close_below < open_above:
            raise ValueError(ERR_LATCH.format(lo=close_below, hi=open_above))
        self.close_below, self.open_above = close_below, open_above
        self.state: GripperCommand = initial

    def update(self, g: float) -> tuple[GripperCommand, bool]:
        """New state for gripper value g and whether it changed."""
        before = self.state
        if g < self.close_below:
            self.state = "clamp"
        elif g > self.open_above:
            self.state = "release"
        return self.state, self.state != before


@dataclasses.dataclass(frozen=True)
class Command:
    """One controller command, Franka base frame, metres."""

    target_m: np.ndarray  # absolute gripper (TCP) target; orientation: keep the current one
    requested_m: np.ndarray  # current position + the policy's displacement, before clamping
    clamped: bool  # the workspace moved the target
    gripper: GripperCommand
    gripper_changed: bool  # send a grasp / open only on a change


class Backend(Protocol):
    """What executes commands: a real robot or a simulation."""

    def gripper_position_m(self) -> np.ndarray:
        """Current gripper (TCP) position, Franka base frame, metres."""

    def apply(self, command: Command) -> None:
        """Start moving to command.target_m and set the fingers."""


class CommandAdapter:
    """Policy actions -> Franka commands for one mounting and workspace."""

    def __init__(
        self,
        workspace: Workspace,
        mount: Mounting = DEFAULT_MOUNTING,
        action_scale_m: float = ACTION_SCALE_M,
        latch: GripperLatch | None = None,
        policy_origin_m: tuple[float, float, float] = FETCH_WORLD_FROM_TABLE_M,
    ):
        self.workspace, self.mount, self.action_scale_m = workspace, mount, action_scale_m
        self.policy_origin_m = np.asarray(policy_origin_m, dtype=float)  # table origin in the policy's frame
        self.latch = latch or GripperLatch()
        self._initial_state = self.latch.state

    @classmethod
    def from_layout(cls, doc: LayoutDoc, **kw) -> CommandAdapter:
        """Adapter for an exported (or measured) layout: its mounting, the workspace over its table and
        the policy frame of its curriculum's robot."""
        kw.setdefault("policy_origin_m", world_from_table_m(doc.settings.robot))
        return cls(Workspace.over_table(doc), doc.table_mounting(), **kw)

    def reset(self, gripper: GripperCommand | None = None) -> None:
        """Start of an episode: the latch goes back to its initial state (or the given one)."""
        self.latch.state = gripper or self._initial_state

    def command(self, action, gripper_position_m) -> Command:
        """The command for one policy action, given the measured gripper position (base frame)."""
        a = np.asarray(action, dtype=float).reshape(-1)
        if a.shape != (4,) or not np.all(np.isfinite(a)):
            raise ValueError(ERR_ACTION.format(shape=np.shape(action)))
        a = np.clip(a, -1.0, 1.0)  # the env clips too
        delta_base = self.mount.vector_to_base(a[:3] * self.action_scale_m)
        requested = np.asarray(gripper_position_m, dtype=float) + delta_base
        target, clamped = self.workspace.clamp(requested)
        state, changed = self.latch.update(float(a[3]))
        return Command(target, requested, clamped, state, changed)

    def step(self, backend: Backend, action) -> Command:
        """Read the gripper position from the backend, build the command, send it; returns it."""
        cmd = self.command(action, backend.gripper_position_m())
        backend.apply(cmd)
        return cmd

    # The policy observes its scene's world frame; these convert positions for it (metres).
    def base_to_policy(self, p_base_m) -> np.ndarray:
        """Franka base frame -> the policy's world frame (what the policy observes)."""
        return self.mount.point_to_table(p_base_m) + self.policy_origin_m

    def policy_to_base(self, p_policy_m) -> np.ndarray:
        """The policy's world frame -> Franka base frame."""
        return self.mount.point_to_base(np.asarray(p_policy_m, dtype=float) - self.policy_origin_m)


def predict_ahead(obs: dict, steps: int, held: bool) -> dict:
    """The observation `steps` control steps ahead, for a loop whose commands reach the robot that
    late: the gripper goes on at the velocity it has now (the observation's own grip displacement
    per step, o[20:23]) and a held cube with it; the relative position and the achieved goal follow.
    Given to the policy in place of `obs`, it asks for the motion from where the gripper will be
    when the command runs (a constant-velocity Smith predictor); everything else is left as seen."""
    o = np.array(obs["observation"], dtype=float, copy=True)
    if steps > 0:
        d = steps * o[20:23]
        o[0:3] += d
        if held:
            o[3:6] += d
        o[6:9] = o[3:6] - o[0:3]
    return {"observation": o, "achieved_goal": o[3:6].copy(), "desired_goal": np.array(obs["desired_goal"], copy=True)}

