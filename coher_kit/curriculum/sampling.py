"""Rejection sampling of cube and goal positions clear of a stage's obstacles.

Everything here is in the scene's world frame (the Fetch world, or the Panda base frame for
`robot: panda`; coher_kit.frames.world_from_table_m), metres. Obstacles are boxes yawed about +z, the cube
is axis-aligned (Fetch resets it with the identity orientation), so a separating-axis test in the
xy plane plus an interval test in z decides overlap exactly, for many candidates at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coher_kit.curriculum.models import Curriculum, Region, ResolvedStage
from coher_kit.frames import FETCH_WORLD_FROM_TABLE_M, world_from_table_m

# "Touching" counts as blocked: a cube closer than this to an obstacle face is rejected.
CONTACT_MARGIN_M = 0.001
# Reach has no cube; its goals keep a cube of this half edge clear of obstacles (room for the fingers).
REACH_GOAL_CLEARANCE_M = 0.025
BATCH = 64  # candidates drawn per numpy call
MAX_BATCHES = 64  # 4,096 tries in all, then SamplingError (never a hang)

ERR_BLOCKED = (
    "stage {index} '{stage}': could not place the {what} in {region} clear of the obstacles "
    "({obstacles}) after {tries} random tries; enlarge the region or move the obstacles"
)


class SamplingError(ValueError):
    """No position clear of the obstacles was found in a region (names stage and region)."""


@dataclass(frozen=True)
class Boxes:
    """Obstacle boxes in the world frame: centres (n, 3), half sizes (n, 3), yaw cos/sin (n,)."""

    centre: np.ndarray
    half: np.ndarray
    cos: np.ndarray
    sin: np.ndarray
    names: tuple[str, ...]

    @classmethod
    def of_stage(cls, stage: ResolvedStage, origin=FETCH_WORLD_FROM_TABLE_M) -> Boxes:
        """The stage's obstacles; origin: the table frame's origin in the world frame, metres."""
        obs = stage.obstacles
        yaw = np.radians([o.yaw_deg for o in obs]) if obs else np.zeros(0)
        return cls(
            centre=np.array([o.center_m for o in obs], dtype=float).reshape(-1, 3) + np.asarray(origin),
            half=np.array([o.size_m for o in obs], dtype=float).reshape(-1, 3) / 2.0,
            cos=np.cos(yaw),
            sin=np.sin(yaw),
            names=tuple(o.name for o in obs),
        )

    def overlaps(self, points: np.ndarray, half: float) -> np.ndarray:
        """(m,) bool: does an axis-aligned cube of half edge `half` at each point (m, 3) touch a box?"""
        points = np.atleast_2d(points)
        if not self.names:
            return np.zeros(len(points), dtype=bool)
        r = half + CONTACT_MARGIN_M
        t = points[:, None, :] - self.centre[None, :, :]  # (m, n, 3)
        c, s = np.abs(self.cos), np.abs(self.sin)
        a, b, hz = self.half[:, 0], self.half[:, 1], self.half[:, 2]
        sep_x = np.abs(t[..., 0]) >= a * c + b * s + r
        sep_y = np.abs(t[..., 1]) >= a * s + b * c + r
        tu = t[..., 0] * self.cos + t[..., 1] * self.sin
        tv = -t[..., 0] * self.sin + t[..., 1] * self.cos
        square = r * (c + s)  # the cube's radius projected on the box's own axes
        sep_u = np.abs(tu) >= a + square
        sep_v = np.abs(tv) >= b + square
        sep_z = np.abs(t[..., 2]) >= hz + r
        return (~(sep_x | sep_y | sep_u | sep_v | sep_z)).any(axis=1)


def describe(region: Region, key: str) -> str:
    """'object.region x=[-0.15, 0.15] y=[0.15, 0.35] (table frame)' for error messages."""
    z = f" z=[{region.z_m[0]:g}, {region.z_m[1]:g}]" if region.z_m is not None else ""
    return f"{key} x=[{region.x_m[0]:g}, {region.x_m[1]:g}] y=[{region.y_m[0]:g}, {region.y_m[1]:g}]{z} (table frame)"


@dataclass(frozen=True)
class PointSampler:
    """Uniform points of a region at a given height law, rejected while they touch an obstacle.

    base_z_m: world z of a resting point (Fetch's `height_offset` for a cube); region.z_m, when
    given, replaces it by table top + U(z_m). air_probability/air_height_m lift the point as
    gymnasium-robotics' pick-and-place goal does. origin: the table frame's origin in the world.
    """

    region: Region
    base_z_m: float
    clearance_m: float
    boxes: Boxes
    error_context: dict
    air_probability: float = 0.0
    air_height_m: tuple[float, float] = (0.0, 0.0)
    origin: tuple[float, float, float] = FETCH_WORLD_FROM_TABLE_M

    def _draw(self, rng: np.random.Generator, n: int) -> np.ndarray:
        ox, oy, oz = self.origin
        x = rng.uniform(self.region.x_m[0] + ox, self.region.x_m[1] + ox, n)
        y = rng.uniform(self.region.y_m[0] + oy, self.region.y_m[1] + oy, n)
        if self.region.z_m is None:
            z = np.full(n, self.base_z_m)
        else:
            z = rng.uniform(self.region.z_m[0] + oz, self.region.z_m[1] + oz, n)
        if self.air_probability > 0:
            lifted = rng.uniform(size=n) < self.air_probability
            z = z + np.where(lifted, rng.uniform(*self.air_height_m, n), 0.0)
        return np.stack([x, y, z], axis=1)

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        """One point (3,), world frame; SamplingError after MAX_BATCHES * BATCH tries."""
        if not self.boxes.names:
            return self._draw(rng, 1)[0]
        for _ in range(MAX_BATCHES):
            cand = self._draw(rng, BATCH)
            free = np.flatnonzero(~self.boxes.overlaps(cand, self.clearance_m))
            if free.size:
                return cand[free[0]]
        raise SamplingError(
            ERR_BLOCKED.format(
                **self.error_context, obstacles=", ".join(self.boxes.names), tries=MAX_BATCHES * BATCH
            )
        )

    def sample_many(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """n points (n, 3) of the same law as `sample`, drawn in batches of n candidates (for
        Monte Carlo estimates over many tasks); SamplingError when a batch of n (at least BATCH)
        holds no free point."""
        out: list[np.ndarray] = []
        got = 0
        while got < n:
            cand = self._draw(rng, max(n, BATCH))
            free = cand[~self.boxes.overlaps(cand, self.clearance_m)] if self.boxes.names else cand
            if not len(free):
                return np.stack([self.sample(rng) for _ in range(n)])  # raises with the region's message
            out.append(free[: n - got])
            got += len(out[-1])
        return np.concatenate(out)

    def blocked(self, point: np.ndarray) -> bool:
        """Whether a given point (3,) touches an obstacle with this sampler's clearance."""
        return bool(self.boxes.overlaps(np.asarray(point, dtype=float)[None], self.clearance_m)[0])



def stage_samplers(
    cur: Curriculum, boxes: Boxes, ctx: dict, rest_z_m: float | None = None
) -> tuple[PointSampler | None, PointSampler]:
    """The cube's (None for reach) and the goal's sampler of one stage, as the env draws them.

    ctx: index and stage name for the error messages. rest_z_m: world z of the resting cube's
    centre; the env passes the settled cube's (Fetch's `height_offset`), None takes the nominal
    table top + half edge (what `validate` checks without a simulation).
    """
    origin = world_from_table_m(cur.robot)
    top = origin[2]
    object_sampler = None
    if cur.task != "reach":
        half = cur.object.half_size_m
        rest = top + half if rest_z_m is None else rest_z_m
        ob_ctx = dict(ctx, what="object", region=describe(cur.object.region, "object.region"))
        object_sampler = PointSampler(cur.object.region, rest, half, boxes, ob_ctx, origin=origin)
        clearance, base_z = half, rest
    else:
        clearance = REACH_GOAL_CLEARANCE_M
        base_z = top + clearance
    goal_ctx = dict(ctx, what="goal", region=describe(cur.goal.region, "goal.region"))
    goal_sampler = PointSampler(
        cur.goal.region, base_z, clearance, boxes, goal_ctx, cur.goal.air_probability, cur.goal.air_height_m,
        origin,
    )
    return object_sampler, goal_sampler
