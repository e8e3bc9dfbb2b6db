"""Where the Franka base sits relative to the table: a translation plus a yaw, and its transforms.

Frames (see coher_kit.frames):
* table frame: origin at the centre of the table top, +x away from the robot, +y to the robot's
  left, +z up, metres;
* Franka base frame (`panda_link0`): origin at the centre of the robot base on its mounting plane,
  +z along joint 1 (up), +x the robot's forward direction, metres.

A `Mounting` is the pose of the Franka base expressed in the table frame: `(x_m, y_m, z_m)` is the
base origin in table coordinates and `yaw_deg` the rotation of the base axes about +z relative to
the table axes. The authors' set-up (paper-facts, coher_kit.frames.FRANKA_BASE_FROM_TABLE_M) is the
base 0.40 m behind the table centre on the table-top plane with aligned axes: x = -0.40, y = z = yaw = 0,
so a table-frame point p has base coordinates p + (0.40, 0, 0).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from coher_kit.frames import FRANKA_BASE_FROM_TABLE_M, world_from_table_m

MOUNT_KEYS = ("x", "y", "z", "yaw")
MOUNT_HELP = (
    "Franka base pose in the TABLE frame (origin: centre of the table top, +x away from the robot, "
    "+y to the robot's left, +z up): 'x=-0.40,y=0,z=0,yaw=0' in metres and degrees (yaw: rotation of "
    "the base axes about +z relative to the table axes). Keys left out keep the default, the authors' "
    "set-up: base 0.40 m behind the table centre on the table-top plane, axes aligned (for a 'robot: "
    "panda' curriculum, its own mounting)."
)
ERR_MOUNT_ITEM = "--mount: '{item}' is not KEY=NUMBER (keys: x, y, z, yaw)"
ERR_MOUNT_KEY = "--mount: unknown key '{key}' (keys: x, y, z, yaw)"
ERR_MOUNT_NUMBER = "--mount: {key}='{value}' is not a finite number"
ERR_MOUNT_DUPLICATE = "--mount: key '{key}' given twice"


class MountError(ValueError):
    """A --mount string that cannot be read; the message is one line for the user."""


def _rot_z(yaw_deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def wrap_deg(angle_deg: float) -> float:
    """Angle in degrees wrapped to (-180, 180]."""
    a = math.fmod(angle_deg, 360.0)
    if a <= -180.0:
        a += 360.0
    elif a > 180.0:
        a -= 360.0
    return 0.0 if a == 0.0 else a  # no -0.0 in files


@dataclasses.dataclass(frozen=True)
class Mounting:
    """Franka base pose in the table frame: position in metres, yaw in degrees about +z."""

    x_m: float = -FRANKA_BASE_FROM_TABLE_M[0]
    y_m: float = -FRANKA_BASE_FROM_TABLE_M[1]
    z_m: float = -FRANKA_BASE_FROM_TABLE_M[2]
    yaw_deg: float = 0.0

    @property
    def base_in_table_m(self) -> np.ndarray:
        """Base origin in the table frame, metres."""
        return np.array([self.x_m, self.y_m, self.z_m])

    @property
    def table_to_base(self) -> np.ndarray:
        """4x4 homogeneous transform taking table-frame points to base-frame points."""
        r = _rot_z(self.yaw_deg).T
        t = -r @ self.base_in_table_m
        m = np.eye(4)
        m[:3, :3], m[:3, 3] = r, t
        return m

    @property
    def base_to_table(self) -> np.ndarray:
        """4x4 homogeneous transform taking base-frame points to table-frame points."""
        m = np.eye(4)
        m[:3, :3], m[:3, 3] = _rot_z(self.yaw_deg), self.base_in_table_m
        return m

    def point_to_base(self, p_table_m) -> np.ndarray:
        """Table-frame point(s) (..., 3), metres -> base frame."""
        m = self.table_to_base
        return np.asarray(p_table_m, dtype=float) @ m[:3, :3].T + m[:3, 3]

    def point_to_table(self, p_base_m) -> np.ndarray:
        """Base-frame point(s) (..., 3), metres -> table frame."""
        m = self.base_to_table
        return np.asarray(p_base_m, dtype=float) @ m[:3, :3].T + m[:3, 3]

    def vector_to_base(self, v_table) -> np.ndarray:
        """Table-frame direction(s) (..., 3), e.g. a displacement -> base frame (rotation only)."""
        return np.asarray(v_table, dtype=float) @ _rot_z(self.yaw_deg)

    def vector_to_table(self, v_base) -> np.ndarray:
        """Base-frame direction(s) (..., 3) -> table frame (rotation only)."""
        return np.asarray(v_base, dtype=float) @ _rot_z(self.yaw_deg).T

    def yaw_to_base(self, yaw_table_deg: float) -> float:
        """Yaw of a box about +z: table-frame degrees -> base-frame degrees, in (-180, 180]."""
        return wrap_deg(yaw_table_deg - self.yaw_deg)

    def yaw_to_table(self, yaw_base_deg: float) -> float:
        """Yaw of a box about +z: base-frame degrees -> table-frame degrees, in (-180, 180]."""
        return wrap_deg(yaw_base_deg + self.yaw_deg)

    @property
    def table_top_z_base_m(self) -> float:
        """Height of the table-top plane in the base frame, metres."""
        return -self.z_m

    def as_mount_string(self) -> str:
        """The --mount string that gives this mounting."""
        x, y, z, yaw = (round(v, 6) + 0.0 for v in (self.x_m, self.y_m, self.z_m, self.yaw_deg))
        return f"x={x:g},y={y:g},z={z:g},yaw={yaw:g}"

    @classmethod
    def from_table_pose_in_base(cls, top_centre_base_m, table_yaw_base_deg: float) -> Mounting:
        """Mounting from a measured table: its top centre (base frame, m) and yaw (base frame, deg)."""
        yaw = wrap_deg(-table_yaw_base_deg)
        # base origin in table frame = -R(yaw) * (table top centre in base frame)
        p = -(_rot_z(yaw) @ np.asarray(top_centre_base_m, dtype=float))
        return cls(float(p[0]), float(p[1]), float(p[2]), yaw)


DEFAULT_MOUNTING = Mounting()
WARN_MOUNT_DIFFERS = (
    "--mount {given} differs from the mounting {name} was simulated (and trained) with, {trained}: "
    "the real Panda then reaches the table from another place than the policy learnt"
)


def curriculum_mounting(robot: str) -> Mounting | None:
    """The Franka mounting a curriculum's scenes are built with: `robot: panda` puts the Panda base
    at the scene's origin (coher_kit.frames.world_from_table_m); None for a robot that is no Franka."""
    if robot != "panda":
        return None
    x, y, z = world_from_table_m(robot)
    return Mounting(-x + 0.0, -y + 0.0, -z + 0.0, 0.0)


def parse_mount(text: str | None) -> Mounting:
    """Read 'x=-0.40,y=0,z=0,yaw=0' (base pose in the table frame); missing keys keep the default."""
    if text is None or not text.strip():
        return DEFAULT_MOUNTING
    values: dict[str, float] = {}
    for item in text.split(","):
        item = item.strip()
        if not item:
            continue
        key, sep, raw = item.partition("=")
        key, raw = key.strip().lower(), raw.strip()
        if not sep or not key:
            raise MountError(ERR_MOUNT_ITEM.format(item=item))
        if key not in MOUNT_KEYS:
            raise MountError(ERR_MOUNT_KEY.format(key=key))
        if key in values:
            raise MountError(ERR_MOUNT_DUPLICATE.format(key=key))
        try:
            value = float(raw)
        except ValueError:
            value = math.nan
        if not math.isfinite(value):
            raise MountError(ERR_MOUNT_NUMBER.format(key=key, value=raw))
        values[key] = value
    d = DEFAULT_MOUNTING
    return Mounting(
        x_m=values.get("x", d.x_m),
        y_m=values.get("y", d.y_m),
        z_m=values.get("z", d.z_m),
        yaw_deg=wrap_deg(values.get("yaw", d.yaw_deg)),
    )
