"""How much of the cube-to-goal region an obstacle blocks: the share of straight segments from a
sampled cube to a sampled goal that pass through the obstacle's box (Monte Carlo, fixed seed).

Push: the cube slides on the table and its goal rests there too, so the segment lies in the plane
at the cube's height; pick-and-place: the straight 3-D segment from the resting cube to the goal,
goals in the air included; reach: from the gripper start to the goal. Each box is widened by the
cube's half edge on every side (the cube's centre must keep that far from a face), which makes
"the cube's path meets the box" a segment-box test. Everything here is in the Fetch world frame of
coher_kit.curriculum.sampling (the Fetch world, or the Panda base frame), metres.
"""

from __future__ import annotations

import numpy as np

from coher_kit.curriculum.models import Curriculum, Obstacle, ResolvedStage
from coher_kit.curriculum.sampling import Boxes, stage_samplers
from coher_kit.curriculum.scaling import cube_half_m
from coher_kit.frames import FETCH_WORLD_FROM_TABLE_M, table_to_world, world_from_table_m

PAIRS = 50_000  # segments per estimate: standard error <= 0.0023 on a share
SEED = 0


def segments_hit_box(p0: np.ndarray, p1: np.ndarray, centre, half, yaw_rad: float = 0.0) -> np.ndarray:
    """(m,) bool: does the closed segment p0[i] -> p1[i] (each (m, 3)) meet the closed box?

    The box has centre (3,), half extents (3,) and a rotation yaw_rad about +z. Slab method: in
    the box's frame the segment p0 + t (p1 - p0), t in [0, 1], is inside the slab |x_k| <= half_k
    for t between the two crossings of its faces; it meets the box when the three t-intervals and
    [0, 1] overlap. A segment parallel to a slab is inside it everywhere or nowhere.
    """
    p0, p1 = np.atleast_2d(np.asarray(p0, float)), np.atleast_2d(np.asarray(p1, float))
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    rot = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])  # world -> box frame
    a = (p0 - np.asarray(centre, float)) @ rot.T
    d = (p1 - p0) @ rot.T
    half = np.asarray(half, float)
    t_in = np.zeros(len(a))
    t_out = np.ones(len(a))
    hit = np.ones(len(a), dtype=bool)
    for k in range(3):
        parallel = np.abs(d[:, k]) < 1e-15
        hit &= ~(parallel & (np.abs(a[:, k]) > half[k]))
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (-half[k] - a[:, k]) / d[:, k]
            t2 = (half[k] - a[:, k]) / d[:, k]
        lo = np.where(parallel, -np.inf, np.minimum(t1, t2))
        hi = np.where(parallel, np.inf, np.maximum(t1, t2))
        t_in, t_out = np.maximum(t_in, lo), np.minimum(t_out, hi)
    return hit & (t_in <= t_out)


def sample_segments(cur: Curriculum, stage: ResolvedStage, n: int = PAIRS, seed: int = SEED) -> tuple[np.ndarray, np.ndarray]:
    """n (start, goal) pairs, each (n, 3), drawn as the env draws cube and goal on `stage`.

    The env's own samplers (coher_kit.curriculum.sampling), so the positions keep clear of the stage's
    obstacles as in training; reach starts every segment at the gripper start."""
    boxes = Boxes.of_stage(stage, world_from_table_m(cur.robot))
    cube, goal = stage_samplers(cur, boxes, {"index": stage.index, "stage": stage.name})
    rng = np.random.default_rng(seed)
    starts = cube.sample_many(rng, n) if cube is not None else np.tile(table_to_world(cur.gripper.start_m, cur.robot), (n, 1))
    return starts, goal.sample_many(rng, n)


def hits(obstacles: tuple[Obstacle, ...], starts: np.ndarray, goals: np.ndarray, margin_m: float,
         origin=FETCH_WORLD_FROM_TABLE_M) -> np.ndarray:
    """(len(obstacles), m) bool: which segments pass through each obstacle widened by margin_m.
    origin: the table frame's origin in the segments' world frame (coher_kit.frames)."""
    probe = ResolvedStage(index=0, name="probe", delta=1.0, obstacles=tuple(obstacles))
    boxes = Boxes.of_stage(probe, origin)
    out = np.zeros((len(obstacles), len(starts)), dtype=bool)
    for i in range(len(obstacles)):
        yaw = float(np.arctan2(boxes.sin[i], boxes.cos[i]))
        out[i] = segments_hit_box(starts, goals, boxes.centre[i], boxes.half[i] + margin_m, yaw)
    return out


def blocked_fractions(cur: Curriculum, stage: ResolvedStage, n: int = PAIRS, seed: int = SEED) -> dict[str, float]:
    """Each obstacle of `stage` by name -> the share of its cube-to-goal segments it blocks."""
    starts, goals = sample_segments(cur, stage, n, seed)
    h = hits(stage.obstacles, starts, goals, cube_half_m(cur), world_from_table_m(cur.robot))
    return {ob.name: float(row.mean()) for ob, row in zip(stage.obstacles, h)}
