"""Meshes of the table and obstacles in the Franka base frame (STL per item and for the scene, GLB).

The vertices are in the base frame (`panda_link0`), metres, so every mesh drops into a viewer or
a planner at the right place without a transform. STL has no colour or names; the GLB keeps both
(one named node per item).

glTF is Y-up (+Y up, +Z towards the viewer, metres): the GLB's items hang under one root node,
`panda_link0`, rotated -90 deg about x, so Blender, three.js and other glTF viewers show the walls
standing; the node's children keep the base-frame coordinates, Z-up (the STLs have no such node:
STL has no convention and planners read them in the base frame).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from coher_kit.franka._io import write_atomic
from coher_kit.franka.layout import LayoutDoc, LayoutItem

MESH_KINDS = ("table", "obstacle")
SCENE_STL = "scene.stl"
SCENE_GLB = "scene.glb"
GLB_ROOT = "panda_link0"
# Z-up base frame -> glTF's Y-up: (x, y, z) -> (x, z, -y), a rotation of -90 deg about x
Z_UP_TO_Y_UP = np.array([[1.0, 0, 0, 0], [0, 0, 1.0, 0], [0, -1.0, 0, 0], [0, 0, 0, 1.0]])


def item_pose(it: LayoutItem) -> np.ndarray:
    """4x4 pose of an item's box centre in the base frame."""
    import trimesh

    m = trimesh.transformations.rotation_matrix(np.radians(it.yaw_deg), (0.0, 0.0, 1.0))
    m[:3, 3] = it.center_m
    return m


def item_mesh(it: LayoutItem):
    """trimesh box of an item (FULL extents), vertices in the base frame, coloured by its rgba."""
    import trimesh

    mesh = trimesh.creation.box(extents=it.size_m, transform=item_pose(it))
    if it.rgba is not None:
        mesh.visual.face_colors = np.round(np.asarray(it.rgba) * 255).astype(np.uint8)
    return mesh


def mesh_files(doc: LayoutDoc, out_dir: str | os.PathLike) -> list[Path]:
    """The files write_meshes writes, in its order: one STL per meshed item, scene.stl, scene.glb."""
    out = Path(out_dir)
    return [*(out / f"{it.name}.stl" for it in doc.items if it.kind in MESH_KINDS), out / SCENE_STL, out / SCENE_GLB]


def write_meshes(doc: LayoutDoc, out_dir: str | os.PathLike) -> list[Path]:
    """<name>.stl for the table and each obstacle, plus scene.stl and scene.glb with all of them."""
    import trimesh

    items = [it for it in doc.items if it.kind in MESH_KINDS]
    *item_paths, scene_stl, scene_glb = mesh_files(doc, out_dir)
    written = []
    scene = trimesh.Scene()
    scene.graph.update(frame_from=scene.graph.base_frame, frame_to=GLB_ROOT, matrix=Z_UP_TO_Y_UP)
    for it, path in zip(items, item_paths):
        mesh = item_mesh(it)
        written.append(write_atomic(path, mesh.export(file_type="stl")))
        scene.add_geometry(mesh, node_name=it.name, geom_name=it.name, parent_node_name=GLB_ROOT)
    combined = trimesh.util.concatenate([item_mesh(it) for it in items])
    written.append(write_atomic(scene_stl, combined.export(file_type="stl")))
    written.append(write_atomic(scene_glb, scene.export(file_type="glb")))
    return written
