"""Pure stage compiler: (curriculum, stage index) -> a fresh `dm_control.mjcf.RootElement`.

The scene is gymnasium-robotics' own Fetch scene for the task (robot, floor, `table0`, `object0`
with its free joint, `target0` site, light) with the curriculum's table and cube sizes, the stage's
obstacles as static boxes named as in the YAML, and the object/goal sampling regions as
non-colliding translucent sites (yellow/blue as in the paper's Fig. 1/2). Everything is placed in
the Fetch world frame (= table frame + coher_kit.frames.FETCH_WORLD_FROM_TABLE_M).
`robot: panda` starts from coher_kit.sim.panda_assets' scene instead (same element names) and
places everything in the Panda base frame (= table frame + FRANKA_BASE_FROM_TABLE_M).
"""

from __future__ import annotations

import hashlib

from dm_control import mjcf

from coher_kit.curriculum.models import Curriculum, Region, StageLookupError
from coher_kit.frames import FETCH_WORLD_FROM_TABLE_M, world_from_table_m, yaw_quat_wxyz
from coher_kit.robots import robot_name_problem
from coher_kit.curriculum import fetch_assets
from coher_kit.sim import panda_assets

OBJECT_REGION_RGBA = (1.0, 0.85, 0.0, 0.25)  # yellow, as in the paper's figures
GOAL_REGION_RGBA = (0.1, 0.3, 1.0, 0.25)  # blue
OBJECT_REGION_SITE = "object_region"
GOAL_REGION_SITE = "goal_region"
# Resting-on-table goals/points for tasks without a cube: the height shown for the goal region.
REGION_MIN_HALF_HEIGHT_M = 0.001
HASH_TEXT_NAME = "coher_kit_source"

ERR_RESERVED_NAME = (
    "stage {stage} '{stage_name}': obstacle name '{name}' is used by the {robot} scene; pick another"
)
ROBOT_TITLES = {"fetch": "Fetch", "panda": "Panda"}


class CompileError(ValueError):
    """A stage cannot be turned into a MuJoCo scene (the message names the stage)."""


def curriculum_digest(curriculum: Curriculum) -> str:
    """sha256 of the curriculum's canonical JSON: identifies what a compiled scene was built from."""
    return hashlib.sha256(curriculum.model_dump_json().encode()).hexdigest()


def check_stage_index(curriculum: Curriculum, index: int | str) -> int:
    """The 0-based index of the stage given by number or name, else a CompileError naming the
    curriculum's stages."""
    try:
        return curriculum.stage_index(index)
    except StageLookupError as e:
        raise CompileError(str(e)) from None


def _world(p_table, origin=FETCH_WORLD_FROM_TABLE_M):
    return tuple(float(a) + b for a, b in zip(p_table, origin))


def region_box(
    region: Region, z_range_m: tuple[float, float], origin=FETCH_WORLD_FROM_TABLE_M
) -> tuple[tuple, tuple]:
    """(centre, half size) of a region's visual box in the scene world frame, metres.

    z_range_m: height range above the table top that the box spans; origin: the table frame's
    origin in the world frame (coher_kit.frames.world_from_table_m).
    """
    lo = (region.x_m[0], region.y_m[0], z_range_m[0])
    hi = (region.x_m[1], region.y_m[1], z_range_m[1])
    centre = _world(tuple((a + b) / 2.0 for a, b in zip(lo, hi)), origin)
    half = tuple(max((b - a) / 2.0, REGION_MIN_HALF_HEIGHT_M) for a, b in zip(lo, hi))
    return centre, half


def goal_z_range(curriculum: Curriculum) -> tuple[float, float]:
    """Heights above the table top where goals can appear (resting cube centre, lift), metres."""
    goal = curriculum.goal
    cube_half = 0.0 if curriculum.task == "reach" else curriculum.object.half_size_m
    lo, hi = goal.region.z_m if goal.region.z_m is not None else (cube_half, cube_half)
    if goal.air_probability > 0:
        hi += goal.air_height_m[1]
    return lo, hi


def _set_contact(geom, condim: int | None, friction: tuple[float, float, float] | None) -> None:
    """Write the curriculum's contact settings; None keeps what the scene (or MuJoCo) has."""
    if condim is not None:
        geom.condim = condim
    if friction is not None:
        geom.friction = friction


def robot_scene(robot: str, task: str) -> mjcf.RootElement:
    """A fresh copy of the robot's base scene for a task (robot, floor, table0, object0, target0)."""
    if robot == "panda":
        return panda_assets.panda_root(task)
    return mjcf.from_xml_string(fetch_assets.inlined_xml(task), model_dir=str(fetch_assets.fetch_dir()))


def reserved_names(robot: str, task: str) -> frozenset[str]:
    """Body, geom and site names of the robot's base scene: an obstacle may not reuse one."""
    return panda_assets.scene_names(task) if robot == "panda" else fetch_assets.scene_names(task)


def compile_stage(curriculum: Curriculum, index: int | str) -> mjcf.RootElement:
    """A fresh MJCF model of stage `index` (number or name); nothing is cached or mutated between calls."""
    index = check_stage_index(curriculum, index)
    stage = curriculum.resolved_stages()[index]
    robot = curriculum.robot
    origin = world_from_table_m(robot)
    root = robot_scene(robot, curriculum.task)
    root.model = f"{curriculum.name}_stage_{index}"
    reserved = reserved_names(robot, curriculum.task)

    # Table: top face stays at table-frame z = 0 (Fetch world z = 0.4) whatever its size.
    w, d, h = curriculum.table.size_m
    table = root.find("body", "table0")
    table.pos = _world((0.0, 0.0, -h / 2.0), origin)
    table.geom[0].size = (w / 2.0, d / 2.0, h / 2.0)

    cube_half = 0.0
    if curriculum.task != "reach":
        cube_half = curriculum.object.half_size_m
        cube = root.find("geom", "object0")
        cube.size = (cube_half, cube_half, cube_half)
        cube.mass = curriculum.object.mass_kg
        _set_contact(cube, stage.object_condim, stage.object_friction)

    for ob in stage.obstacles:
        if ob.name in reserved:
            raise CompileError(ERR_RESERVED_NAME.format(
                stage=index, stage_name=stage.name, name=ob.name, robot=ROBOT_TITLES[robot]
            ))
        if robot_name_problem(ob.name):
            raise CompileError(f"stage {index} '{stage.name}': {robot_name_problem(ob.name)}")
        body = root.worldbody.add("body", name=ob.name, pos=_world(ob.center_m, origin), quat=yaw_quat_wxyz(ob.yaw_deg))
        geom = body.add("geom", name=ob.name, type="box", size=tuple(s / 2.0 for s in ob.size_m), rgba=ob.rgba)
        _set_contact(geom, ob.condim, ob.friction)

    # Sampling regions as sites: sites never collide, and every MuJoCo viewer draws group 0.
    if curriculum.task != "reach":
        centre, half = region_box(curriculum.object.region, (0.0, 2.0 * cube_half), origin)
        root.worldbody.add(
            "site", name=OBJECT_REGION_SITE, type="box", pos=centre, size=half, rgba=OBJECT_REGION_RGBA
        )
    lo, hi = goal_z_range(curriculum)
    centre, half = region_box(curriculum.goal.region, (lo - cube_half, hi + cube_half), origin)
    root.worldbody.add("site", name=GOAL_REGION_SITE, type="box", pos=centre, size=half, rgba=GOAL_REGION_RGBA)

    # Provenance: which curriculum content and stage this scene was built from (checked on load).
    root.custom.add("text", name=HASH_TEXT_NAME, data=f"sha256={curriculum_digest(curriculum)} stage={index}")
    return root


def compile_all(curriculum: Curriculum) -> list[mjcf.RootElement]:
    """Every stage of the curriculum, in order."""
    return [compile_stage(curriculum, i) for i in range(len(curriculum.stages))]
