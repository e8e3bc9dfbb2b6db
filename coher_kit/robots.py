"""What `validate` knows about each robot's workspace, without a simulation (table frame, metres).

Reach: a sphere around the shoulder beyond which nothing is reachable. Keep-out: where the robot
itself stands, so that no obstacle may be put there.
* Fetch: shoulder-lift joint at the initial pose, and the sum of the link offsets from there to the
  grip site (0.219 + 0.133 + 0.197 + 0.1245 + 0.1385 + 0.1664 + 0.02), both read off
  gymnasium-robotics' fetch/robot.xml with mujoco 4.0.1. Fetch stands off the table: no keep-out.
* Panda: reach 0.855 m (Franka datasheet via secondary sources) around joint 2, 0.333 m above the
  base origin (Panda DH parameter d1); the base sits 0.40 m behind the table centre on the
  table-top plane (coher_kit.frames.FRANKA_BASE_FROM_TABLE_M). Keep-out: a vertical cylinder of
  radius PANDA_KEEP_OUT_RADIUS_M around joint 1 (link 0 and link 1 are about 0.11 m in radius).
"""

from __future__ import annotations

import dataclasses

from coher_kit.frames import FRANKA_BASE_FROM_TABLE_M

# Names of the robot's parts in a compiled scene: Fetch's bodies, geoms and sites (robot0:*), the
# grip frame and mocap body both robots share (robot0:gripper_link, robot0:mocap), the Panda's links
# (panda0_*) and its stand (coher_kit.sim.panda_assets). Obstacles may not be named like them.
ROBOT_NAME_PREFIXES = ("robot0:", "panda0_")
ROBOT_NAMES = frozenset({"panda_stand"})
ERR_ROBOT_NAME = "obstacle name '{name}' starts with '{prefix}', which names the robot's parts; pick another"


def is_robot_name(name: str) -> bool:
    """Whether a body, geom or site name of a compiled scene belongs to the robot (either robot)."""
    return name.startswith(ROBOT_NAME_PREFIXES) or name in ROBOT_NAMES


def robot_name_problem(name: str) -> str | None:
    """The message for an obstacle named like a robot part by its prefix (None: the name is free of them)."""
    prefix = next((p for p in ROBOT_NAME_PREFIXES if name.startswith(p)), None)
    return ERR_ROBOT_NAME.format(name=name, prefix=prefix) if prefix else None

PANDA_REACH_M = 0.855
PANDA_SHOULDER_BASE_M = (0.0, 0.0, 0.333)
PANDA_KEEP_OUT_RADIUS_M = 0.15
FETCH_SHOULDER_TABLE_M = (-0.4585, -0.0048, 0.3873)
FETCH_REACH_M = 0.998


@dataclasses.dataclass(frozen=True)
class Workspace:
    """A robot's reach sphere and keep-out cylinder, table frame, metres."""

    title: str
    shoulder_table_m: tuple[float, float, float]
    reach_m: float
    keep_out_axis_xy_m: tuple[float, float] | None = None  # vertical axis of the keep-out cylinder
    keep_out_radius_m: float = 0.0


WORKSPACES = {
    "fetch": Workspace("Fetch", FETCH_SHOULDER_TABLE_M, FETCH_REACH_M),
    "panda": Workspace(
        "Panda",
        tuple(s - o for s, o in zip(PANDA_SHOULDER_BASE_M, FRANKA_BASE_FROM_TABLE_M)),
        PANDA_REACH_M,
        (-FRANKA_BASE_FROM_TABLE_M[0], -FRANKA_BASE_FROM_TABLE_M[1]),
        PANDA_KEEP_OUT_RADIUS_M,
    ),
}
