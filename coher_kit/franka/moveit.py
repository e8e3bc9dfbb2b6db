"""MoveIt planning scene of a layout: the `.scene` text format and a PlanningScene (CollisionObject) YAML.

Both put the table and every obstacle as a BOX primitive with FULL side lengths centred on its pose
(shape_msgs/SolidPrimitive), in the frame `panda_link0` (the Franka base frame of the layout).
* `.scene` follows MoveIt's PlanningScene::saveGeometryToStream: the scene name, then per object
  `* id`, the object pose (position line, quaternion x y z w line), the shape count, `box`,
  `lx ly lz`, the shape pose relative to the object, `r g b a`, the subframe count; a final `.`.
  Load it in RViz's MoveIt panel ("Scene Objects" > "Import") or with `moveit_ros_planning`'s
  `moveit_publish_scene_from_text`.
* `collision_objects.yaml` is a moveit_msgs/PlanningScene diff message:
  `ros2 topic pub --once /planning_scene moveit_msgs/msg/PlanningScene "$(cat collision_objects.yaml)"`.
"""

from __future__ import annotations

import os
from pathlib import Path

import yaml

from coher_kit.franka._io import write_atomic
from coher_kit.franka.layout import BASE_FRAME, LayoutDoc, LayoutItem
from coher_kit.franka.meshes import MESH_KINDS
from coher_kit.frames import yaw_quat_wxyz

BOX = 1  # shape_msgs/SolidPrimitive.BOX
ADD = 0  # moveit_msgs/CollisionObject.ADD
SCENE_YAML = "collision_objects.yaml"


def _f(x: float) -> str:
    return f"{round(x, 6) + 0.0:.6g}"


def collision_items(doc: LayoutDoc) -> list[LayoutItem]:
    return [it for it in doc.items if it.kind in MESH_KINDS]


def scene_name(doc: LayoutDoc) -> str:
    return f"{doc.source.curriculum_name}_{doc.source.stage_name}"


def _quat_xyzw(yaw_deg: float) -> tuple[float, float, float, float]:
    w, x, y, z = yaw_quat_wxyz(yaw_deg)
    return (x, y, z, w)


def scene_text(doc: LayoutDoc) -> str:
    """MoveIt `.scene` text (new format, with object poses and subframe counts)."""
    lines = [scene_name(doc)]
    for it in collision_items(doc):
        lines.append(f"* {it.name}")
        lines.append(" ".join(_f(v) for v in it.center_m))
        lines.append(" ".join(_f(v) for v in _quat_xyzw(it.yaw_deg)))
        lines.append("1")
        lines.append("box")
        lines.append(" ".join(_f(v) for v in it.size_m))
        lines.append("0 0 0")  # the box sits at the object's pose
        lines.append("0 0 0 1")
        lines.append(" ".join(_f(v) for v in (it.rgba or (0.5, 0.5, 0.5, 1.0))))
        lines.append("0")  # no subframes
    lines.append(".")
    return "\n".join(lines) + "\n"


def _pose(position, quat_xyzw) -> dict:
    return {
        "position": dict(zip("xyz", (round(v, 6) + 0.0 for v in position))),
        "orientation": dict(zip("xyzw", (round(v, 9) + 0.0 for v in quat_xyzw))),
    }


def planning_scene_msg(doc: LayoutDoc) -> dict:
    """moveit_msgs/PlanningScene (is_diff) with one CollisionObject per box, as plain data."""
    objects, colours = [], []
    for it in collision_items(doc):
        objects.append(
            {
                "header": {"frame_id": BASE_FRAME},
                "id": it.name,
                "pose": _pose(it.center_m, _quat_xyzw(it.yaw_deg)),
                "primitives": [{"type": BOX, "dimensions": [round(v, 6) + 0.0 for v in it.size_m]}],
                "primitive_poses": [_pose((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))],
                "operation": ADD,
            }
        )
        if it.rgba is not None:
            colours.append({"id": it.name, "color": dict(zip("rgba", (float(v) for v in it.rgba)))})
    return {"name": scene_name(doc), "is_diff": True, "world": {"collision_objects": objects}, "object_colors": colours}


def moveit_files(doc: LayoutDoc, out_dir: str | os.PathLike) -> list[Path]:
    """The files write_moveit writes, in its order."""
    return [Path(out_dir) / f"{scene_name(doc)}.scene", Path(out_dir) / SCENE_YAML]


def write_moveit(doc: LayoutDoc, out_dir: str | os.PathLike) -> list[Path]:
    """Write <scene name>.scene and collision_objects.yaml into out_dir; returns the paths."""
    scene_path, yaml_path = moveit_files(doc, out_dir)
    header = (
        f"# MoveIt PlanningScene diff, frame {BASE_FRAME}, metres; BOX dimensions are FULL side lengths.\n"
        f"# ros2 topic pub --once /planning_scene moveit_msgs/msg/PlanningScene \"$(cat {SCENE_YAML})\"\n"
    )
    body = yaml.safe_dump(planning_scene_msg(doc), sort_keys=False, default_flow_style=None, width=100)
    return [
        write_atomic(scene_path, scene_text(doc)),
        write_atomic(yaml_path, header + body),
    ]

