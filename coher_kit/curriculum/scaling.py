"""One obstacle at a fraction s of its final size: the growth rule of `curriculum generate --strategy
grow` and of `train --difficulty auto`.

Frames and units: the table frame of coher_kit.frames, metres, FULL box extents. The grown box
always lies inside the final one (same centre in x-y, same bottom), so growing an obstacle only
ever closes space: the cube and goal positions that are free at s = 1 are free at every s, and a
MuJoCo model compiled at s = 1 bounds every smaller box (its bounding volumes stay valid).
"""

from __future__ import annotations

from coher_kit.curriculum.models import Curriculum, Obstacle

# An obstacle is "low" when it is at most this many cube half sizes tall (two cube edges: 0.1 m
# for the paper's 5 cm cube, the height of the push walls). A cube slides against such a wall at
# any height above a few millimetres, so growing its height would change nothing on the table;
# it grows along its longer side instead, from its centre. A taller obstacle is one the gripper
# (with or without the cube) goes over; it grows in height from the table up.
LOW_HEIGHT_IN_HALF_SIZES = 4.0
_EPS_M = 1e-9


def cube_half_m(cur: Curriculum) -> float:
    """Half edge of the thing moved past the obstacles: the cube, or for reach the goal clearance
    of coher_kit.curriculum.sampling (a cube of that size at the gripper)."""
    from coher_kit.curriculum.sampling import REACH_GOAL_CLEARANCE_M

    return cur.object.half_size_m if cur.object is not None else REACH_GOAL_CLEARANCE_M


def is_low(ob: Obstacle, cube_half_m: float) -> bool:
    """Whether `ob` grows along its length (low) rather than in height."""
    return ob.size_m[2] <= LOW_HEIGHT_IN_HALF_SIZES * cube_half_m + _EPS_M


def grown(ob: Obstacle, s: float, cube_half_m: float) -> Obstacle | None:
    """`ob` at the fraction s in [0, 1] of its final size; None at s = 0 (not there yet).

    Low obstacles (is_low) scale their longer horizontal side (x or y of the box, before yaw) by s
    about their centre; the others scale their height by s, keeping their bottom where it is (a
    box on the table stays on the table). cube_half_m: the cube's half edge (reach: the goal
    clearance of coher_kit.curriculum.sampling).
    """
    if not 0.0 <= s <= 1.0:
        raise ValueError(f"obstacle scale must be in [0, 1], got {s}")
    if s == 0.0:
        return None
    if s == 1.0:
        return ob
    w, d, h = ob.size_m
    if is_low(ob, cube_half_m):
        size = (w * s, d, h) if w >= d else (w, d * s, h)
        return ob.model_copy(update={"size_m": size})
    bottom = ob.center_m[2] - h / 2.0
    resting = len(ob.pos_m) == 2 or abs(bottom) < _EPS_M  # on the table: [x, y] says so exactly
    pos = ob.pos_m[:2] if resting else (ob.pos_m[0], ob.pos_m[1], bottom + h * s / 2.0)
    return ob.model_copy(update={"size_m": (w, d, h * s), "pos_m": pos})


def grown_all(obstacles, s: float, cube_half_m: float) -> tuple[Obstacle, ...]:
    """Every obstacle at the fraction s (none at s = 0), in their order."""
    out = (grown(ob, s, cube_half_m) for ob in obstacles)
    return tuple(ob for ob in out if ob is not None)


def growth_axis(ob: Obstacle, cube_half_m: float) -> str:
    """'length' or 'height': what grows (for the comments of generated stages)."""
    return "length" if is_low(ob, cube_half_m) else "height"
