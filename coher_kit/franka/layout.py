"""A curriculum stage as a real-world layout in the Franka base frame (layout.json / layout.csv).

Every item (table, obstacles, cube and goal sampling regions, gripper start) is a box given by its
centre, FULL size and yaw in the Franka base frame (`panda_link0`, metres, degrees; see
coher_kit.franka.mounting). The axis-aligned min/max corners and the heights above the table top
are derived from those three and written for the person measuring the real scene;
`import-franka` reads back only centre, size and yaw.
"""

from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from coher_kit.curriculum.checks import gripper_start_below_table
from coher_kit.curriculum.models import Curriculum, Region, ResolvedStage
from coher_kit.frames import box_footprint_xy
from coher_kit.franka._io import write_atomic
from coher_kit.franka.mounting import Mounting
# Panda reach: a sphere around joint 2 (the shoulder); numbers and sources in coher_kit.robots.
from coher_kit.robots import PANDA_REACH_M, PANDA_SHOULDER_BASE_M

LAYOUT_FORMAT = "coher-kit/franka-layout"
LAYOUT_VERSION = 1
BASE_FRAME = "panda_link0"
BASE_FRAME_DEFINITION = (
    "Franka base frame (panda_link0): origin at the centre of the robot base on its mounting plane, "
    "+z along joint 1 (up), +x the robot's forward direction (towards the table), +y to the robot's left"
)
MOUNTING_CONVENTION = (
    "x_m, y_m, z_m: the Franka base origin in the TABLE frame (origin at the centre of the table top, "
    "+x away from the robot, +y to the robot's left, +z up); yaw_deg: rotation of the base axes about +z "
    "relative to the table axes. Same as the --mount option of export-franka."
)
EDITING_NOTE = (
    "After measuring the real scene, edit center_m, size_m and yaw_deg of the items (base frame) and run "
    "`coher-kit import-franka layout.json`. min/max corners and heights are derived: import-franka ignores "
    "them (it warns when they disagree with the centre). The table item defines the table frame on import."
)
TABLE_RGBA = (0.55, 0.42, 0.30, 1.0)
REGION_RGBA = {"object_region": (1.0, 0.85, 0.0, 0.5), "goal_region": (0.1, 0.4, 1.0, 0.5)}
DIGITS = 6  # micrometres: far below what a tape measure gives, and round trips stay exact
# Tolerances for "resting on the table" and "below the table": 1 mm, a careful tape measurement.
TOUCH_TOL_M = 1e-3

WARN_REACH = (
    "{name} ({kind}): corner {corner} is {dist:.3f} m from the Panda shoulder, beyond its {reach:.3f} m reach"
)
WARN_BELOW = "{name} ({kind}): its bottom is {depth:.3f} m below the table top"
WARN_FLOATING = "{name}: its bottom is {gap:.3f} m above the table top (the real box needs a support)"

Kind = Literal["table", "obstacle", "object_region", "goal_region", "goal_air_volume", "gripper_start"]
Vec3 = tuple[float, float, float]
NonNegative = Annotated[float, Field(ge=0)]


class _Model(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)


class LayoutItem(_Model):
    """One box of the layout, base frame. Regions are boxes of the sampled points (cube centres)."""

    name: str
    kind: Kind
    center_m: Vec3 = Field(description="box centre, base frame, metres")
    size_m: tuple[NonNegative, NonNegative, NonNegative] = Field(
        description="FULL extents along the box's own x, y, z, metres (0 for flat regions and points)"
    )
    yaw_deg: float = Field(description="rotation of the box about +z in the base frame, degrees")
    min_corner_m: Vec3 | None = Field(default=None, description="derived: axis-aligned lower corner")
    max_corner_m: Vec3 | None = Field(default=None, description="derived: axis-aligned upper corner")
    bottom_above_table_m: float | None = Field(default=None, description="derived: bottom above the table top")
    height_above_table_m: float | None = Field(default=None, description="derived: top above the table top")
    rgba: tuple[float, float, float, float] | None = None
    # simulation only (not measured): the obstacle's contact settings, so that import-franka keeps them
    condim: int | None = Field(default=None, description="obstacles: MuJoCo contact dimensionality (simulation)")
    friction: Vec3 | None = Field(default=None, description="obstacles: MuJoCo friction (simulation)")
    rests_on_table: bool | None = Field(
        default=None, description="regions: sampled points rest on the table (the curriculum gives no z range)"
    )


class Source(_Model):
    curriculum_path: str
    curriculum_sha256: str
    curriculum_name: str
    stage_index: int = Field(description="0-based, as --stage and every message count stages")
    stage_name: str

    @model_validator(mode="before")
    @classmethod
    def _drop_stage_number(cls, data):
        # layouts written before 2026-12-24 also carry a 1-based `stage_number`: one numbering now
        if isinstance(data, dict) and "stage_number" in data:
            data = {k: v for k, v in data.items() if k != "stage_number"}
        return data


class Settings(_Model):
    """The curriculum's non-geometric settings, so that import-franka can rebuild a whole file."""

    description: str = ""
    task: Literal["push", "pick_and_place", "reach"]
    robot: str
    episode_steps: int
    distance_threshold_m: float
    object_half_size_m: float | None = None
    object_mass_kg: float | None = None
    object_condim: int | None = None
    object_friction: Vec3 | None = None
    goal_air_probability: float = 0.0
    goal_air_height_m: tuple[float, float] = (0.0, 0.45)
    test_rollouts: int
    every_episodes: int
    stage_delta: float


class MountingRecord(_Model):
    """Where the Franka base stood when the layout was made (import-franka compares the table with it)."""

    convention: str
    x_m: float
    y_m: float
    z_m: float
    yaw_deg: float
    mount_option: str


class LayoutDoc(_Model):
    format: Literal["coher-kit/franka-layout"] = LAYOUT_FORMAT
    version: Literal[1] = LAYOUT_VERSION
    units: dict[str, str] = {"length": "m", "angle": "deg"}
    frame: dict[str, str] = {"name": BASE_FRAME, "definition": BASE_FRAME_DEFINITION}
    mounting: MountingRecord
    transform: dict[str, str | list[list[float]]]
    source: Source
    reach: dict[str, float | str | list[float]]
    settings: Settings
    editing: str = EDITING_NOTE
    items: tuple[LayoutItem, ...]
    warnings: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()

    def item(self, name: str) -> LayoutItem:
        for it in self.items:
            if it.name == name:
                return it
        raise KeyError(name)

    def of_kind(self, kind: str) -> list[LayoutItem]:
        return [it for it in self.items if it.kind == kind]

    @property
    def table(self) -> LayoutItem:
        """The (first) item of kind 'table'."""
        for it in self.items:
            if it.kind == "table":
                return it
        raise KeyError("table")

    def table_mounting(self) -> Mounting:
        """The mounting implied by the table item: base pose in the frame of this (measured) table."""
        t = self.table
        top = np.asarray(t.center_m) + np.array([0.0, 0.0, t.size_m[2] / 2.0])
        return Mounting.from_table_pose_in_base(top, t.yaw_deg)

    @property
    def table_top_z_m(self) -> float:
        """Table-top height in the base frame, from the table item (metres)."""
        t = self.table
        return t.center_m[2] + t.size_m[2] / 2.0


def _r(x: float, digits: int = DIGITS) -> float:
    return round(float(x), digits) + 0.0  # + 0.0 turns -0.0 into 0.0


def _v(p) -> Vec3:
    return tuple(_r(c) for c in p)  # type: ignore[return-value]


def box_corners(center_m, size_m, yaw_deg: float) -> np.ndarray:
    """The 8 corners (8, 3) of a box yawed about +z, same frame as center_m, metres."""
    foot = box_footprint_xy(center_m[:2], size_m[:2], yaw_deg)
    zs = (center_m[2] - size_m[2] / 2.0, center_m[2] + size_m[2] / 2.0)
    return np.array([[x, y, z] for z in zs for x, y in foot])


def make_item(name: str, kind: str, center_m, size_m, yaw_deg: float, table_top_z_m: float, **extra) -> LayoutItem:
    """A layout item with its derived corners and heights, numbers rounded to micrometres."""
    corners = box_corners(np.asarray(center_m, float), np.asarray(size_m, float), yaw_deg)
    return LayoutItem(
        name=name,
        kind=kind,
        center_m=_v(center_m),
        size_m=_v(size_m),
        yaw_deg=_r(yaw_deg),
        min_corner_m=_v(corners.min(axis=0)),
        max_corner_m=_v(corners.max(axis=0)),
        bottom_above_table_m=_r(corners[:, 2].min() - table_top_z_m),
        height_above_table_m=_r(corners[:, 2].max() - table_top_z_m),
        **extra,
    )


def _region_box(region: Region, rest_z: float) -> tuple[np.ndarray, np.ndarray]:
    """Centre and size of a sampling region, table frame; z from z_m or the resting height."""
    z = region.z_m if region.z_m is not None else (rest_z, rest_z)
    lo = np.array([region.x_m[0], region.y_m[0], z[0]])
    hi = np.array([region.x_m[1], region.y_m[1], z[1]])
    return (lo + hi) / 2.0, hi - lo


# The layout's own item names, and the stem of the combined meshes (meshes/scene.stl, .glb): an
# obstacle of the same name would overwrite that mesh and give MoveIt two objects of one id.
ITEM_NAMES = ("table", "object_region", "goal_region", "goal_air_volume", "gripper_start", "scene")
ERR_ITEM_NAME = ("stage {index} '{stage}': obstacle name '{name}' is also a name of the layout's own items "
                 "({names}); rename the obstacle to export this stage")


def layout_items(cur: Curriculum, stage: ResolvedStage, mount: Mounting) -> list[LayoutItem]:
    """Table, obstacles, regions and gripper start of one stage, in the base frame (StageError
    when an obstacle's name is one of ITEM_NAMES)."""
    from coher_kit.franka._io import StageError

    for ob in stage.obstacles:
        if ob.name in ITEM_NAMES:
            raise StageError(ERR_ITEM_NAME.format(index=stage.index, stage=stage.name, name=ob.name,
                                                  names=", ".join(ITEM_NAMES)))
    top = mount.table_top_z_base_m
    yaw0 = mount.yaw_to_base(0.0)
    w, d, h = cur.table.size_m
    items = [make_item("table", "table", mount.point_to_base((0, 0, -h / 2)), (w, d, h), yaw0, top, rgba=TABLE_RGBA)]
    for ob in stage.obstacles:
        items.append(
            make_item(
                ob.name, "obstacle", mount.point_to_base(ob.center_m), ob.size_m, mount.yaw_to_base(ob.yaw_deg),
                top, rgba=tuple(ob.rgba), condim=ob.condim, friction=ob.friction,
            )
        )
    rest = cur.object.half_size_m if cur.object is not None else 0.0
    if cur.object is not None:
        c, s = _region_box(cur.object.region, rest)
        items.append(
            make_item("object_region", "object_region", mount.point_to_base(c), s, yaw0, top,
                      rgba=REGION_RGBA["object_region"], rests_on_table=cur.object.region.z_m is None)
        )
    c, s = _region_box(cur.goal.region, rest)
    items.append(
        make_item("goal_region", "goal_region", mount.point_to_base(c), s, yaw0, top,
                  rgba=REGION_RGBA["goal_region"], rests_on_table=cur.goal.region.z_m is None)
    )
    if cur.goal.air_probability > 0:
        # Where lifted goals can be: the goal region raised by the air-height range (information only).
        lo = c - s / 2 + np.array([0, 0, cur.goal.air_height_m[0]])
        hi = c + s / 2 + np.array([0, 0, cur.goal.air_height_m[1]])
        air_centre = mount.point_to_base((lo + hi) / 2)
        items.append(make_item("goal_air_volume", "goal_air_volume", air_centre, hi - lo, yaw0, top))
    grip = mount.point_to_base(cur.gripper.start_m)
    items.append(make_item("gripper_start", "gripper_start", grip, (0, 0, 0), yaw0, top))
    return items


def layout_notes(items: list[LayoutItem], table_top_z_m: float) -> list[str]:
    """What the person building the scene should know that is not a problem (Fetch's push start)."""
    out = []
    for it in items:
        if it.kind == "gripper_start":
            below = gripper_start_below_table(it.center_m[2] - table_top_z_m)
            if below is not None and below[0] == "note":
                out.append(f"gripper_start: {below[1]}")
    return out


def layout_warnings(items: list[LayoutItem], table_top_z_m: float) -> list[str]:
    """Reach and below-the-table warnings; items are in the base frame."""
    out = []
    shoulder = np.asarray(PANDA_SHOULDER_BASE_M)
    for it in items:
        corners = box_corners(np.asarray(it.center_m), np.asarray(it.size_m), it.yaw_deg)
        if it.kind == "table":
            corners = corners[4:]  # only the top face has to be reachable
        dist = np.linalg.norm(corners - shoulder, axis=1)
        k = int(np.argmax(dist))
        if dist[k] > PANDA_REACH_M:
            corner = "(" + ", ".join(f"{c:.3f}" for c in corners[k]) + ")"
            out.append(WARN_REACH.format(name=it.name, kind=it.kind, corner=corner, dist=dist[k], reach=PANDA_REACH_M))
        if it.kind == "table":
            continue
        bottom = float(corners[:, 2].min()) - table_top_z_m
        if it.kind == "gripper_start":  # validate's rule (Fetch's push start is below the top)
            below = gripper_start_below_table(bottom)
            if below is not None and below[0] == "warning":
                out.append(f"gripper_start: {below[1]}")
            continue
        if bottom < -TOUCH_TOL_M:
            out.append(WARN_BELOW.format(name=it.name, kind=it.kind, depth=-bottom))
        elif it.kind == "obstacle" and bottom > TOUCH_TOL_M:
            out.append(WARN_FLOATING.format(name=it.name, gap=bottom))
    return out


def _matrix(m: np.ndarray) -> list[list[float]]:
    return [[_r(v, 9) for v in row] for row in m]


def build_layout(
    cur: Curriculum, stage: ResolvedStage, mount: Mounting, source_path: str, source_sha256: str
) -> LayoutDoc:
    """The layout document of one stage for a Franka mounted at `mount`."""
    items = layout_items(cur, stage, mount)
    return LayoutDoc(
        mounting=MountingRecord(
            convention=MOUNTING_CONVENTION,
            x_m=_r(mount.x_m), y_m=_r(mount.y_m), z_m=_r(mount.z_m), yaw_deg=_r(mount.yaw_deg),
            mount_option=mount.as_mount_string(),
        ),
        transform={
            "description": "p_base = table_to_base @ [p_table, 1]; p_table = base_to_table @ [p_base, 1]",
            "table_to_base": _matrix(mount.table_to_base),
            "base_to_table": _matrix(mount.base_to_table),
        },
        source=Source(
            curriculum_path=source_path, curriculum_sha256=source_sha256, curriculum_name=cur.name,
            stage_index=stage.index, stage_name=stage.name,
        ),
        reach={
            "radius_m": PANDA_REACH_M,
            "centre_m": list(PANDA_SHOULDER_BASE_M),
            "note": "sphere around the Panda's joint 2 (shoulder); a warning lists every item that leaves it",
        },
        settings=Settings(
            description=cur.description, task=cur.task, robot=cur.robot, episode_steps=cur.episode_steps,
            distance_threshold_m=cur.distance_threshold_m,
            object_half_size_m=cur.object.half_size_m if cur.object else None,
            object_mass_kg=cur.object.mass_kg if cur.object else None,
            object_condim=stage.object_condim,
            object_friction=stage.object_friction,
            goal_air_probability=cur.goal.air_probability, goal_air_height_m=cur.goal.air_height_m,
            test_rollouts=cur.evaluation.test_rollouts, every_episodes=cur.evaluation.every_episodes,
            stage_delta=stage.delta,
        ),
        items=tuple(items),
        warnings=tuple(layout_warnings(items, mount.table_top_z_base_m)),
        notes=tuple(layout_notes(items, mount.table_top_z_base_m)),
    )


CSV_COLUMNS = (
    "name", "kind", "frame",
    "center_x_m", "center_y_m", "center_z_m", "size_x_m", "size_y_m", "size_z_m", "yaw_deg",
    "min_x_m", "min_y_m", "min_z_m", "max_x_m", "max_y_m", "max_z_m",
    "bottom_above_table_m", "height_above_table_m",
)  # fmt: skip


def _dumps(obj, indent: int = 0) -> str:
    """JSON with 2-space indent, lists of numbers kept on one line (easier to read and to edit)."""
    pad, inner = " " * indent, " " * (indent + 2)
    if isinstance(obj, dict):
        if not obj:
            return "{}"
        body = ",\n".join(f"{inner}{json.dumps(k)}: {_dumps(v, indent + 2)}" for k, v in obj.items())
        return "{\n" + body + "\n" + pad + "}"
    if isinstance(obj, list):
        if all(not isinstance(v, (dict, list)) for v in obj):
            return "[" + ", ".join(json.dumps(v) for v in obj) + "]"
        return "[\n" + ",\n".join(inner + _dumps(v, indent + 2) for v in obj) + "\n" + pad + "]"
    return json.dumps(obj)


def layout_json(doc: LayoutDoc) -> str:
    return _dumps(doc.model_dump(mode="json")) + "\n"


def layout_csv(doc: LayoutDoc) -> str:
    """One row per item, base frame, metres and degrees (units in the column names)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    for it in doc.items:
        nums = (*it.center_m, *it.size_m, it.yaw_deg, *it.min_corner_m, *it.max_corner_m,
                it.bottom_above_table_m, it.height_above_table_m)  # fmt: skip
        w.writerow([it.name, it.kind, BASE_FRAME, *(f"{v:.4f}" for v in nums)])
    return buf.getvalue()


def layout_files(doc: LayoutDoc, out_dir: str | os.PathLike) -> list[Path]:
    """The files write_layout writes, in its order."""
    return [Path(out_dir) / "layout.json", Path(out_dir) / "layout.csv"]


def write_layout(doc: LayoutDoc, out_dir: str | os.PathLike) -> list[Path]:
    """Write layout.json and layout.csv into out_dir (atomically); returns the paths."""
    json_path, csv_path = layout_files(doc, out_dir)
    return [write_atomic(json_path, layout_json(doc)), write_atomic(csv_path, layout_csv(doc))]


def read_layout(path: str | os.PathLike) -> LayoutDoc:
    """Parse a layout.json (raises OSError, json.JSONDecodeError or pydantic.ValidationError)."""
    return LayoutDoc.model_validate(json.loads(Path(path).read_text(encoding="utf-8")))
