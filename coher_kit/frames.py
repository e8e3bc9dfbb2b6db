"""Frames and units shared by every part of coher-kit.

Table frame (the frame of every YAML position): origin at the centre of the table top, +x away
from the robot, +y to the robot's left, +z up, metres, yaw in degrees about +z.
Fetch world (gymnasium-robotics Fetch scenes) = table frame + FETCH_WORLD_FROM_TABLE_M.
Franka base (the authors' real set-up) = table frame + FRANKA_BASE_FROM_TABLE_M, axes aligned.
World frame of a compiled scene, per robot (WORLD_FROM_TABLE_M): the Fetch world for `fetch`, the
Panda base frame for `panda` (as in the authors' FrankaPickAndPlace-v1).
Source of both offsets: gymnasium-robotics' fetch/*.xml (table0 at (1.3, 0.75, 0.2), half height
0.2) and the authors' Franka pick-and-place scene (erdiphd/COHER), see shared paper-facts.
"""

from __future__ import annotations

import math

import numpy as np

FETCH_WORLD_FROM_TABLE_M = (1.30, 0.75, 0.40)
FRANKA_BASE_FROM_TABLE_M = (0.40, 0.0, 0.0)
WORLD_FROM_TABLE_M = {"fetch": FETCH_WORLD_FROM_TABLE_M, "panda": FRANKA_BASE_FROM_TABLE_M}


def world_from_table_m(robot: str) -> tuple[float, float, float]:
    """Offset (metres) from the table frame to the compiled scene's world frame for a robot."""
    return WORLD_FROM_TABLE_M[robot]


def table_to_world(p_table_m, robot: str) -> np.ndarray:
    """Table-frame point(s) (..., 3), metres -> the robot's scene world frame."""
    return np.asarray(p_table_m, dtype=float) + np.asarray(WORLD_FROM_TABLE_M[robot])


def world_to_table(p_world_m, robot: str) -> np.ndarray:
    """The robot's scene world point(s) (..., 3), metres -> table frame."""
    return np.asarray(p_world_m, dtype=float) - np.asarray(WORLD_FROM_TABLE_M[robot])


def table_to_fetch_world(p_table_m) -> np.ndarray:
    """Table-frame point(s) (..., 3) in metres -> Fetch world frame."""
    return np.asarray(p_table_m, dtype=float) + np.asarray(FETCH_WORLD_FROM_TABLE_M)


def fetch_world_to_table(p_world_m) -> np.ndarray:
    """Fetch world point(s) (..., 3) in metres -> table frame."""
    return np.asarray(p_world_m, dtype=float) - np.asarray(FETCH_WORLD_FROM_TABLE_M)


def yaw_quat_wxyz(yaw_deg: float) -> tuple[float, float, float, float]:
    """Unit quaternion (w, x, y, z) of a rotation by yaw_deg degrees about +z."""
    half = math.radians(yaw_deg) / 2.0
    return (math.cos(half), 0.0, 0.0, math.sin(half))


def box_footprint_xy(center_xy, size_xy, yaw_deg: float) -> np.ndarray:
    """Corners (4, 2) of a yawed rectangle of FULL size (w, d), counter-clockwise, metres."""
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    hw, hd = size_xy[0] / 2.0, size_xy[1] / 2.0
    local = np.array([[-hw, -hd], [hw, -hd], [hw, hd], [-hw, hd]])
    rot = np.array([[c, -s], [s, c]])
    return local @ rot.T + np.asarray(center_xy, dtype=float)
