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
