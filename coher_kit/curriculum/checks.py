"""Geometry and consistency checks of a curriculum, all in one place.

Each check returns (yaml path, message, severity); the loader turns paths into file lines. Frames:
table frame, metres (see coher_kit.frames).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from coher_kit.frames import box_footprint_xy, world_from_table_m
from coher_kit.curriculum.models import Curriculum, Obstacle, Region, resolve_stage_problems
from coher_kit.curriculum.sampling import (
    BATCH, CONTACT_MARGIN_M, MAX_BATCHES, REACH_GOAL_CLEARANCE_M, Boxes, SamplingError, stage_samplers,
)
from coher_kit.robots import WORKSPACES, robot_name_problem

# Keep-out radius around the gripper start (the Fetch gripper's fingers span about 0.1 m).
GRIPPER_CLEARANCE_M = 0.05
EPS = 1e-9
# Fetch's own push set-up puts the mocap target at reset 45 mm below the table-top plane
# (gymnasium-robotics' _env_setup: the grip site + (-0.498, 0.005, -0.431)); the table stops the
# gripper, which settles about 16 mm above the top. A gripper start down to that depth is Fetch's
# set-up, accepted by validate and export-franka alike (with a note from the export, whose layout
# a real robot follows); a deeper one is a warning in both.
FETCH_START_DEPTH_M = 0.045
START_DEPTH_TOL_M = 1e-3
NOTE_START_BELOW = (
    "the gripper start is {mm:.1f} mm below the table top, as in Fetch's push set-up: a mocap target that "
    "the table stops (the simulated gripper settles on the table top); start the real gripper above the table"
)
WARN_START_BELOW = (
    "the gripper start is {mm:.1f} mm below the table top, deeper than Fetch's push set-up ({fetch:.0f} mm): "
    "the table stops the gripper short of it"
)
GRID = 48  # grid points per axis for the "is anything left free" test

Check = tuple[str, str, str]  # (path, message, severity)


def _clip_polygon(poly: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Sutherland-Hodgman clip of a convex polygon (n, 2) against the box [lo, hi]."""
    for axis in (0, 1):
        for bound, keep_below in ((hi[axis], True), (lo[axis], False)):
            if len(poly) == 0:
                return poly
            out = []
            for a, b in zip(poly, np.roll(poly, -1, axis=0)):
                ina = a[axis] <= bound if keep_below else a[axis] >= bound
                inb = b[axis] <= bound if keep_below else b[axis] >= bound
                if ina:
                    out.append(a)
                if ina != inb:
                    t = (bound - a[axis]) / (b[axis] - a[axis])
                    out.append(a + t * (b - a))
            poly = np.array(out).reshape(-1, 2)
    return poly


def _area(poly: np.ndarray) -> float:
    if len(poly) < 3:
        return 0.0
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def covered_fraction(ob: Obstacle, region: Region) -> float:
    """Fraction of the region's area (x-y) under the obstacle's footprint."""
    if region.area_m2 <= 0:
        return 0.0
    lo = np.array([region.x_m[0], region.y_m[0]])
    hi = np.array([region.x_m[1], region.y_m[1]])
    clipped = _clip_polygon(box_footprint_xy(ob.center_m[:2], ob.size_m[:2], ob.yaw_deg), lo, hi)
    return min(1.0, _area(clipped) / region.area_m2)


def _local_xy(ob: Obstacle, pts: np.ndarray) -> np.ndarray:
    c, s = math.cos(math.radians(ob.yaw_deg)), math.sin(math.radians(ob.yaw_deg))
    d = pts - np.asarray(ob.center_m[:2])
    return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], axis=-1)


def free_fraction(obstacles, region: Region, margin_m: float, height_m: float) -> float:
    """Fraction of a grid over the region where a point keeps margin_m from every obstacle
    whose bottom is below height_m (obstacles higher up do not block a resting cube)."""
    xs = np.linspace(*region.x_m, GRID)
    ys = np.linspace(*region.y_m, GRID)
    pts = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
    free = np.ones(len(pts), dtype=bool)
    for ob in obstacles:
        if ob.center_m[2] - ob.size_m[2] / 2 >= height_m:
            continue
        loc = np.abs(_local_xy(ob, pts))
        inside = (loc[:, 0] < ob.size_m[0] / 2 + margin_m) & (loc[:, 1] < ob.size_m[1] / 2 + margin_m)
        free &= ~inside
    return float(free.mean())


def _point_box_distance(ob: Obstacle, p) -> float:
    loc = _local_xy(ob, np.asarray(p[:2], dtype=float)[None])[0]
    dz = p[2] - ob.center_m[2]
    q = np.abs(np.array([loc[0], loc[1], dz])) - np.asarray(ob.size_m) / 2
    return float(np.linalg.norm(np.maximum(q, 0.0)))


def _region_corners(region: Region, z_rest: float) -> np.ndarray:
    zs = region.z_m if region.z_m is not None else (0.0, 0.0)
    return np.array([[x, y, z_rest + z] for x in region.x_m for y in region.y_m for z in zs])


def _outside_table(region: Region, half: np.ndarray) -> tuple[float, float]:
    """How far (x, y) the region reaches beyond +-half, metres (negative: inside)."""
    return max(abs(region.x_m[0]), abs(region.x_m[1])) - half[0], max(abs(region.y_m[0]), abs(region.y_m[1])) - half[1]


def _scene_names(robot: str, task: str) -> frozenset[str]:
    """The robot scene's body/geom/site names; none where its assets are missing (compiling says so).
    Both are read with lxml: neither imports MuJoCo or dm_control."""
    from coher_kit.curriculum import fetch_assets

    try:
        if robot == "panda":
            from coher_kit.sim import panda_assets

            return panda_assets.scene_names(task)
        return fetch_assets.scene_names(task)
    except (ModuleNotFoundError, FileNotFoundError):
        return frozenset()


def _in_keep_out(ws, points: np.ndarray) -> bool:
    """Whether any of the points (n, 3) lies inside the robot's keep-out cylinder."""
    if ws.keep_out_axis_xy_m is None:
        return False
    d = np.linalg.norm(np.asarray(points)[:, :2] - np.asarray(ws.keep_out_axis_xy_m), axis=1)
    return bool(np.any(d < ws.keep_out_radius_m - EPS))


def _footprint_in_keep_out(ws, corners: np.ndarray) -> bool:
    """Whether a (yawed) rectangle, corners (4, 2), comes closer to the keep-out axis than its radius."""
    if ws.keep_out_axis_xy_m is None:
        return False
    p = np.asarray(ws.keep_out_axis_xy_m)
    dist = min(_segment_distance(p, a, b) for a, b in zip(corners, np.roll(corners, -1, axis=0)))
    edges = zip(corners, np.roll(corners, -1, axis=0))  # counter-clockwise: inside is left of every edge
    inside = all((b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) >= 0 for a, b in edges)
    return inside or dist < ws.keep_out_radius_m - EPS


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    t = float(np.clip(np.dot(p - a, ab) / max(float(np.dot(ab, ab)), EPS), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + t * ab)))


def _sampler_probe(cur: Curriculum, stage) -> list[tuple[str, str]]:
    """(label, message) for each region where the env's rejection sampler finds no place for the
    cube or the goal of `stage`: the samplers coher_kit.sim.env builds, drawn as its probe at
    construction draws them (one generator of seed 0, the cube first), which would raise
    SamplingError when the env is made. The env rests the cube at its settled height, this probe at
    the nominal one."""
    boxes = Boxes.of_stage(stage, world_from_table_m(cur.robot))
    if not boxes.names:
        return []
    cube, goal = stage_samplers(cur, boxes, {"index": stage.index, "stage": stage.name})
    samplers = [("object region", "cube", cube)] if cube is not None else []
    samplers.append(("goal region", "goal", goal))
    out, probe = [], np.random.default_rng(0)
    for label, what, sampler in samplers:
        try:
            sampler.sample(probe)
        except SamplingError:
            out.append((label, f"the env finds no place for the {what} in the {label} clear of the obstacles "
                        f"({', '.join(boxes.names)}; {MAX_BATCHES * BATCH} random tries, {CONTACT_MARGIN_M * 1000:g} mm "
                        "clearance); enlarge the region or move the obstacles"))
    return out


@dataclass(frozen=True)
class _Setting:
    """What every check of one curriculum reads: the robot's workspace, the table's half extents
    (x, y), the cube's half edge (0 for reach), the sampling regions as (yaml path, label, region,
    resting z) and the gripper start with whether it is anywhere near the table."""

    ws: object
    half: np.ndarray
    cube_h: float
    regions: tuple[tuple[str, str, Region, float], ...]
    grip_start: tuple[float, float, float]
    grip: np.ndarray
    grip_near: bool


def _setting(cur: Curriculum) -> _Setting:
    ws = WORKSPACES[cur.robot]
    cube_h = cur.object.half_size_m if cur.object else 0.0
    goal_rest_z = cube_h  # a resting goal sits at the cube centre height
    regions: list[tuple[str, str, Region, float]] = []
    if cur.object is not None:
        regions.append(("object.region", "object region", cur.object.region, cube_h))
    regions.append(("goal.region", "goal region", cur.goal.region, goal_rest_z))
    far = math.dist(cur.gripper.start_m, ws.shoulder_table_m)
    return _Setting(
        ws=ws,
        half=np.asarray(cur.table.size_m[:2]) / 2,
        cube_h=cube_h,
        regions=tuple(regions),
        grip_start=cur.gripper.start_m,
        grip=np.asarray(cur.gripper.start_m, dtype=float),
        grip_near=far <= 10 * ws.reach_m,  # False for inf and nan too
    )


def _task_checks(cur: Curriculum) -> list[Check]:
    """Settings that do not fit the task: a reach goal without heights, push goals in the air."""
    out: list[Check] = []
    if cur.task == "reach" and cur.goal.region.z_m is None:
        out.append(("goal.region", "a reach task needs z_m (goal height above the table)", "error"))
    if cur.task == "push" and cur.goal.air_probability > 0:
        out.append(("goal.air_probability", "push keeps the gripper closed; goals in the air cannot be reached", "warning"))
    return out


def _region_edge_checks(cur: Curriculum, s: _Setting) -> list[Check]:
    """Sampling regions beyond the table edge (a cube at the edge of its region hanging over it)."""
    out: list[Check] = []
    if cur.object is not None:
        over = max(_outside_table(cur.object.region, s.half))
        if over > EPS:
            out.append(("object.region", f"extends {over:.3f} m beyond the table edge", "error"))
        elif max(_outside_table(cur.object.region, s.half - s.cube_h)) > EPS:
            out.append(("object.region", "a cube sampled at its edge hangs over the table edge", "warning"))
    if cur.task != "reach":
        over = max(_outside_table(cur.goal.region, s.half))
        if over > EPS:
            out.append(("goal.region", f"extends {over:.3f} m beyond the table edge", "error"))
    return out


def _reach_checks(cur: Curriculum, s: _Setting) -> list[Check]:
    """Regions (with lifted goals) beyond the arm's reach or in its keep-out, and the gripper
    start beyond the reach."""
    out: list[Check] = []
    ws = s.ws
    shoulder = np.asarray(ws.shoulder_table_m)
    for path, label, region, rest in s.regions:
        lift = cur.goal.air_height_m[1] if label == "goal region" and cur.goal.air_probability > 0 else 0.0
        corners = _region_corners(region, rest)
        corners = np.vstack([corners, corners + [0.0, 0.0, lift]])
        far = float(np.max(np.linalg.norm(corners - shoulder, axis=1)))
        if far > ws.reach_m:
            out.append((path, f"parts are {far:.3f} m from the {ws.title} shoulder, beyond its {ws.reach_m} m reach", "warning"))
        if _in_keep_out(ws, corners):
            out.append((path, f"reaches within {ws.keep_out_radius_m} m of the {ws.title} base axis, where the arm "
                        "itself stands", "warning"))
    far = math.dist(cur.gripper.start_m, ws.shoulder_table_m)
    if not s.grip_near:
        out.append(("gripper.start_m", f"is {far:.3g} m from the {ws.title} shoulder: not a place by the table", "error"))
    elif far > ws.reach_m:
        out.append(("gripper.start_m", f"is {far:.3f} m from the {ws.title} shoulder, beyond its {ws.reach_m} m reach "
                    "(the arm stops short of it)", "warning"))
    below = gripper_start_below_table(s.grip[2]) if s.grip_near else None
    if below is not None and below[0] == "warning":
        out.append(("gripper.start_m", below[1], "warning"))
    return out


def gripper_start_below_table(z_m: float) -> tuple[str, str] | None:
    """('note' | 'warning', message) for a gripper start z_m (table frame, metres) below the table
    top; None when it is not below. The one rule validate and export-franka share."""
    depth = -float(z_m)
    if depth <= START_DEPTH_TOL_M:
        return None
    if depth <= FETCH_START_DEPTH_M + START_DEPTH_TOL_M:
        return "note", NOTE_START_BELOW.format(mm=depth * 1e3)
    return "warning", WARN_START_BELOW.format(mm=depth * 1e3, fetch=FETCH_START_DEPTH_M * 1e3)


def _obstacle_placement_checks(ob: Obstacle, p: str, s: _Setting, reserved: frozenset[str]) -> list[Check]:
    """One obstacle as written at yaml path `p`: its name, the keep-out, the table edge and top,
    the gripper start."""
    out: list[Check] = []
    ws = s.ws
    if ob.name in reserved:
        out.append((p + ".name", f"obstacle name '{ob.name}' is used by the {ws.title} scene; pick another", "error"))
    elif robot_name_problem(ob.name):
        out.append((p + ".name", robot_name_problem(ob.name), "error"))
    corners = box_footprint_xy(ob.center_m[:2], ob.size_m[:2], ob.yaw_deg)
    if _footprint_in_keep_out(ws, corners):
        out.append((p, f"'{ob.name}' stands within {ws.keep_out_radius_m} m of the {ws.title} base axis, "
                    "where the arm itself stands", "error"))
    over = float(np.max(np.abs(corners) - s.half))
    if over > EPS:
        out.append((p, f"footprint of '{ob.name}' extends {over:.3f} m beyond the table edge", "error"))
    bottom = ob.center_m[2] - ob.size_m[2] / 2
    if bottom < -EPS:
        out.append((p + ".pos_m", f"bottom of '{ob.name}' is {-bottom:.3f} m below the table top", "error"))
    if s.grip_near and _point_box_distance(ob, s.grip) < GRIPPER_CLEARANCE_M:
        out.append((p, f"'{ob.name}' overlaps the gripper start {list(s.grip_start)} "
                    f"(keep {GRIPPER_CLEARANCE_M} m clear)", "error"))
    return out


def _obstacle_cover_checks(ob: Obstacle, p: str, s: _Setting) -> tuple[list[Check], set[str]]:
    """How much of each sampling region one obstacle covers, and the labels of those it covers
    whole (at every height)."""
    out: list[Check] = []
    whole: set[str] = set()
    bottom = ob.center_m[2] - ob.size_m[2] / 2
    for _, label, region, rest in s.regions:
        every_height = True  # the box blocks the region's points at all their heights
        if region.z_m is not None:  # points at heights z_m (reach goals): the box must meet that band
            clear = s.cube_h or REACH_GOAL_CLEARANCE_M
            top = ob.center_m[2] + ob.size_m[2] / 2
            if bottom >= region.z_m[1] + clear or top <= region.z_m[0] - clear:
                continue
            every_height = bottom - clear <= region.z_m[0] and top + clear >= region.z_m[1]
        elif bottom >= rest + s.cube_h:
            continue  # floats above a resting cube or goal
        frac = covered_fraction(ob, region)
        if frac >= 1 - 1e-9 and every_height:
            out.append((p, f"'{ob.name}' covers the whole {label}", "error"))
            whole.add(label)
        elif frac > 0:
            at = "" if every_height else " at some of its heights"
            out.append((p, f"'{ob.name}' covers {frac:.0%} of the {label}{at}", "warning"))
    return out, whole


def _obstacle_checks(cur: Curriculum, s: _Setting) -> tuple[list[Check], set[tuple[int, str]]]:
    """Every obstacle as written in each stage (its complete list or its `add`), and the
    (stage, region label) pairs that one of the stage's own obstacles covers whole."""
    reserved = _scene_names(cur.robot, cur.task)
    out: list[Check] = []
    covered: set[tuple[int, str]] = set()
    for i, st in enumerate(cur.stages):
        key, items = ("obstacles", st.obstacles) if st.obstacles is not None else ("add", st.add)
        for j, ob in enumerate(items):
            p = f"stages[{i}].{key}[{j}]"
            out += _obstacle_placement_checks(ob, p, s, reserved)
            cover, whole = _obstacle_cover_checks(ob, p, s)
            out += cover
            covered |= {(i, label) for label in whole}
    return out, covered


def _stage_checks(cur: Curriculum, s: _Setting, resolved, covered: set[tuple[int, str]]) -> list[Check]:
    """Each resolved stage: room left for the cube and the goal (grid, then the env's own
    sampler), and a stage identical to the one before it."""
    out: list[Check] = []
    for i, rs in enumerate(resolved):
        blocked = {label for k, label in covered if k == i}  # said already, for this stage
        for path, label, region, rest in s.regions:
            if label == "goal region" and (region.z_m is not None or cur.goal.air_probability >= 1):
                continue  # goals in the air can pass over obstacles
            if free_fraction(rs.obstacles, region, s.cube_h, rest + s.cube_h) == 0.0:
                out.append((f"stages[{i}]", f"obstacles leave no free place in the {label}", "error"))
                blocked.add(label)
        # the env's own samplers, as it probes them when it is built: the exact 3-D test with its
        # contact margin, which the grid above (resting heights only) can miss
        for label, message in _sampler_probe(cur, rs):
            if label not in blocked:
                out.append((f"stages[{i}]", message, "error"))
        if i > 0 and rs.model_copy(update={"index": i - 1, "name": resolved[i - 1].name}) == resolved[i - 1]:
            out.append((f"stages[{i}]", f"stage '{rs.name}' is identical to the previous stage", "warning"))
    return out


def check_curriculum(cur: Curriculum) -> list[Check]:
    """Every consistency and geometry problem of a schema-valid curriculum, in file order within
    each kind: names, task, region edges, reach, obstacles, stages."""
    resolved, name_problems = resolve_stage_problems(cur.stages, cur.object)
    s = _setting(cur)
    out: list[Check] = [(p, m, "error") for p, m in name_problems]
    out += _task_checks(cur)
    out += _region_edge_checks(cur, s)
    out += _reach_checks(cur, s)
    obstacle_problems, covered = _obstacle_checks(cur, s)
    out += obstacle_problems
    out += _stage_checks(cur, s, resolved, covered)
    return out
