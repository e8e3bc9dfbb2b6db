"""layout.json (as measured in the real scene) -> a one-stage curriculum, so the policy can be checked
in simulation on the as-built scene.

The measured table defines the table frame: its top centre is the origin and its yaw the axes, so
every other item is re-expressed relative to the real table (the simulated robot stands where the
curriculum's robot stands relative to the table). Only `center_m`, `size_m` and `yaw_deg` of the
items are read; derived corners that disagree with them are named in a note.

Measurements carry a stated tolerance (default 5 mm, `import-franka --tolerance-mm`): an obstacle
or region measured up to that far beyond the table edge (a wall flush with the edge and a degree
off square) is moved inward onto the table, and a box up to that far below or above the table top
rests on it, each with a warning in mm; farther than that is an error in mm.
"""

from __future__ import annotations

import math

import numpy as np
import pydantic
import yaml

from coher_kit.curriculum.checks import check_curriculum
from coher_kit.curriculum.models import MAGENTA_RGBA, Curriculum
from coher_kit.curriculum.problems import path_to_str
from coher_kit.franka.layout import TOUCH_TOL_M, LayoutDoc, LayoutItem, make_item
from coher_kit.frames import box_footprint_xy
from coher_kit.franka.mounting import Mounting

ERR_NO_ITEM = "items: no item of kind '{kind}' (an exported layout.json always has one)"
ERR_TWO_ITEMS = "items: {n} items of kind '{kind}', expected one"
ERR_INVALID = "the imported stage is not a valid curriculum: {msg}"
WARN_TABLE_MOVED = (
    "table: measured {dist_mm:.1f} mm and {yaw:.2f} deg away from where the export put it; every item is "
    "re-expressed relative to the measured table (as-built mounting: {mount})"
)
NOTE_DERIVED = (
    "import read center_m/size_m/yaw_deg; the derived min/max corners of {names} (up to {mm:.1f} mm off "
    "them) were ignored, as layout.json's note says"
)
WARN_NUDGED = (
    "{name}: measured {mm:.1f} mm beyond the table edge, within the {tol:.1f} mm measurement tolerance: "
    "moved {mm:.1f} mm inward onto the table"
)
ERR_BEYOND = (
    "{name}: measured {mm:.1f} mm beyond the table edge, more than the {tol:.1f} mm measurement tolerance "
    "(check the measurement, or give --tolerance-mm)"
)
WARN_RESTS = (
    "{name}: bottom measured {mm:.1f} mm {where} the table top, within the {tol:.1f} mm measurement tolerance: "
    "it rests on the table"
)
DEFAULT_TOLERANCE_M = 0.005
WARN_REGION_YAW = "{name}: yawed {yaw:.2f} deg against the table; curriculum regions are axis-aligned, yaw dropped"
MOVED_TOL_M, MOVED_TOL_DEG = 1e-3, 0.1
YAW_TOL_DEG = 0.5
# 10 micrometres: absorbs the export's micrometre rounding after a rotation, so values such as
# 0.35 come back exactly; far below what a person measures.
DIGITS = 5


class LayoutImportError(ValueError):
    """A layout that cannot become a curriculum; the message is one line for the user."""


def _r(x: float) -> float:
    return round(float(x), DIGITS) + 0.0


def _one(doc: LayoutDoc, kind: str, required: bool = True) -> LayoutItem | None:
    found = doc.of_kind(kind)
    if len(found) > 1:
        raise LayoutImportError(ERR_TWO_ITEMS.format(n=len(found), kind=kind))
    if not found and required:
        raise LayoutImportError(ERR_NO_ITEM.format(kind=kind))
    return found[0] if found else None


def _derived_note(doc: LayoutDoc) -> list[str]:
    """One note naming the items whose stale corners were ignored (editing the centre, as the sheet
    says, leaves them stale: not a mistake)."""
    off: dict[str, float] = {}
    top = doc.table_top_z_m
    for it in doc.items:
        if it.min_corner_m is None or it.max_corner_m is None:
            continue
        fresh = make_item(it.name, it.kind, it.center_m, it.size_m, it.yaw_deg, top)
        err = max(
            np.abs(np.subtract(fresh.min_corner_m, it.min_corner_m)).max(),
            np.abs(np.subtract(fresh.max_corner_m, it.max_corner_m)).max(),
        )
        if err > TOUCH_TOL_M:
            off[it.name] = err
    if not off:
        return []
    return [NOTE_DERIVED.format(names=", ".join(off), mm=max(off.values()) * 1e3)]


def _onto_table(name: str, centre_xy, size_xy, yaw_deg: float, half_xy, tol_m: float, warnings: list[str]) -> np.ndarray:
    """The footprint centre moved inward by its overhang over the table edge when that is within
    the measurement tolerance (LayoutImportError beyond it); table frame, metres."""
    centre = np.array(centre_xy, dtype=float)
    corners = box_footprint_xy(centre, size_xy, yaw_deg)
    over = np.maximum(np.abs(corners) - half_xy, 0.0).max(axis=0)  # per axis, metres
    worst = float(over.max())
    if worst <= 10 ** -DIGITS:  # the export's own rounding after a rotation, not a measurement
        return centre
    if worst > tol_m + 1e-9:
        raise LayoutImportError(ERR_BEYOND.format(name=name, mm=worst * 1e3, tol=tol_m * 1e3))
    side = np.sign(corners[np.argmax(np.abs(corners), axis=0), [0, 1]])  # the edge each axis pokes over
    # 20 micrometres more, so that rounding the written numbers (DIGITS) cannot put it back over
    centre -= side * np.where(over > 0, over + 2 * 10**-DIGITS, 0.0)
    warnings.append(WARN_NUDGED.format(name=name, mm=worst * 1e3, tol=tol_m * 1e3))
    return centre


def _region(it: LayoutItem, mount: Mounting, warnings: list[str], half_xy, tol_m: float, on_table: bool = True) -> dict:
    c = mount.point_to_table(it.center_m)
    yaw = mount.yaw_to_table(it.yaw_deg)
    if abs(yaw) > YAW_TOL_DEG:
        warnings.append(WARN_REGION_YAW.format(name=it.name, yaw=yaw))
    w, d, h = it.size_m
    if on_table:  # cube regions and resting goals; a reach goal region may reach beyond the table
        c[:2] = _onto_table(it.name, c[:2], (w, d), 0.0, half_xy, tol_m, warnings)
    out = {"x_m": [_r(c[0] - w / 2), _r(c[0] + w / 2)], "y_m": [_r(c[1] - d / 2), _r(c[1] + d / 2)]}
    if not it.rests_on_table:
        out["z_m"] = [_r(c[2] - h / 2), _r(c[2] + h / 2)]
    return out


def _obstacle(it: LayoutItem, mount: Mounting, half_xy, tol_m: float, warnings: list[str]) -> dict:
    c = mount.point_to_table(it.center_m)
    yaw = mount.yaw_to_table(it.yaw_deg)
    c[:2] = _onto_table(it.name, c[:2], it.size_m[:2], yaw, half_xy, tol_m, warnings)
    bottom = c[2] - it.size_m[2] / 2.0
    # A box measured within the tolerance of the table top rests on it: no z (the curriculum then
    # puts its bottom exactly on the table).
    rests = abs(bottom) <= max(tol_m, TOUCH_TOL_M)
    if rests and abs(bottom) > TOUCH_TOL_M:
        warnings.append(WARN_RESTS.format(name=it.name, mm=abs(bottom) * 1e3, where="below" if bottom < 0 else "above",
                                          tol=tol_m * 1e3))
    pos = [_r(c[0]), _r(c[1])] if rests else [_r(c[0]), _r(c[1]), _r(c[2])]
    out = {"name": it.name, "size_m": [_r(v) for v in it.size_m], "pos_m": pos}
    if yaw != 0.0:
        out["yaw_deg"] = _r(yaw)
    rgba = tuple(it.rgba) if it.rgba is not None else MAGENTA_RGBA
    if rgba != MAGENTA_RGBA:
        out["rgba"] = [_r(v) for v in rgba]
    _contact(out, it.condim, it.friction)
    return out


def _contact(out: dict, condim: int | None, friction) -> None:
    """The simulation's contact settings, carried through the layout unchanged (only when set)."""
    if condim is not None:
        out["condim"] = condim
    if friction is not None:
        out["friction"] = [float(v) for v in friction]


def import_layout(doc: LayoutDoc, tolerance_m: float = DEFAULT_TOLERANCE_M) -> tuple[Curriculum, dict, list[str]]:
    """The as-built one-stage curriculum, its plain data (for YAML) and the import warnings (notes
    first). tolerance_m: how far a measurement may put an item beyond the table edge or off the
    table top and still be taken as on it, metres."""
    table = _one(doc, "table")
    half_xy = np.asarray(table.size_m[:2], dtype=float) / 2.0
    warnings = _derived_note(doc)
    mount = doc.table_mounting()
    m0 = doc.mounting
    moved = math.dist((mount.x_m, mount.y_m, mount.z_m), (m0.x_m, m0.y_m, m0.z_m))
    turned = abs(mount.yaw_to_table(-m0.yaw_deg))  # wrapped difference of the two yaws
    if moved > MOVED_TOL_M or turned > MOVED_TOL_DEG:
        warnings.append(WARN_TABLE_MOVED.format(dist_mm=moved * 1e3, yaw=turned, mount=mount.as_mount_string()))
    s = doc.settings
    data: dict = {
        "name": f"{doc.source.curriculum_name}_as_built"[:64],
        "description": f"as-built stage '{doc.source.stage_name}' of '{doc.source.curriculum_name}' "
        f"(imported from a Franka layout)",
        "task": s.task,
        "robot": s.robot,
        "episode_steps": s.episode_steps,
        "distance_threshold_m": s.distance_threshold_m,
        "table": {"size_m": [_r(v) for v in table.size_m]},
    }
    obj = _one(doc, "object_region", required=s.task != "reach")
    if obj is not None:
        data["object"] = {
            "half_size_m": s.object_half_size_m,
            "mass_kg": s.object_mass_kg,
            "region": _region(obj, mount, warnings, half_xy, tolerance_m),
        }
        _contact(data["object"], s.object_condim, s.object_friction)
    data["goal"] = {
        "region": _region(_one(doc, "goal_region"), mount, warnings, half_xy, tolerance_m, on_table=s.task != "reach"),
        "air_probability": s.goal_air_probability,
        "air_height_m": list(s.goal_air_height_m),
    }
    grip = mount.point_to_table(_one(doc, "gripper_start").center_m)
    data["gripper"] = {"start_m": [_r(v) for v in grip]}
    data["evaluation"] = {"test_rollouts": s.test_rollouts, "every_episodes": s.every_episodes}
    data["stages"] = [
        {
            "name": doc.source.stage_name,
            "delta": s.stage_delta,
            "obstacles": [_obstacle(it, mount, half_xy, tolerance_m, warnings) for it in doc.of_kind("obstacle")],
        }
    ]
    try:
        cur = Curriculum.model_validate(data)
    except pydantic.ValidationError as e:
        first = e.errors(include_url=False)[0]
        where = path_to_str(tuple(first["loc"]))
        raise LayoutImportError(ERR_INVALID.format(msg=f"{where}: {first['msg']}")) from None
    for path, msg, severity in check_curriculum(cur):
        if severity == "error":
            raise LayoutImportError(ERR_INVALID.format(msg=f"{path}: {msg}"))
        warnings.append(f"{path}: {msg}")
    return cur, data, warnings


class _FlowLists(yaml.SafeDumper):
    pass


_FlowLists.add_representer(
    list,
    lambda d, v: d.represent_sequence(
        "tag:yaml.org,2002:seq", v, flow_style=all(not isinstance(x, (dict, list)) for x in v)
    ),
)


def curriculum_yaml(data: dict, doc: LayoutDoc, layout_sha256: str) -> str:
    """YAML text of an imported curriculum, with a header saying where it came from."""
    src = doc.source

    def one_line(text: str) -> str:  # hand-edited fields stay inside their comment line
        return " ".join(str(text).splitlines())

    header = (
        "# Generated by `coher-kit import-franka` from a Franka layout (sha256 "
        f"{layout_sha256[:16]}...),\n# as-built stage {src.stage_index} '{one_line(src.stage_name)}' of "
        f"'{one_line(src.curriculum_path)}' (sha256 {one_line(src.curriculum_sha256)[:16]}...).\n"
        "# Positions are in the table frame of the measured table (see coher_kit.frames).\n"
    )
    return header + yaml.dump(data, Dumper=_FlowLists, sort_keys=False, allow_unicode=True, width=100)
