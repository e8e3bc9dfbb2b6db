"""Compiled MuJoCo model -> primitives in viser's units (pure; the server only draws them).

What is drawn is what the compiled model contains, not a re-drawing of the YAML: every visible geom
and site of the stage's `mujoco.MjModel`, posed by `mujoco.mj_forward`. The unit conversions live
here and nowhere else:
* boxes: MuJoCo `size` is HALF extents, viser `dimensions` are FULL extents;
* orientation: MuJoCo stores 3x3 matrices in mjData (`geom_xmat`), viser wants quaternions
  (w, x, y, z); both are right-handed, no axis swap (the scene is shown with +z up);
* colours: MuJoCo rgba floats in [0, 1]; viser reads float tuples as 0-1 (ints as 0-255), so colours
  are always returned as Python floats, with alpha split off as `opacity`.
Positions are in the compiled scene's world frame (the Fetch world = table frame +
coher_kit.frames.FETCH_WORLD_FROM_TABLE_M, or the Panda base frame for `robot: panda`), metres.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import mujoco
import numpy as np
import trimesh

from coher_kit.frames import FETCH_WORLD_FROM_TABLE_M
from coher_kit.robots import is_robot_name
from coher_kit.sim.compiler import GOAL_REGION_SITE, OBJECT_REGION_SITE

# MuJoCo's own default rgba: a geom or site with a material and this rgba shows the material colour.
MUJOCO_DEFAULT_RGBA = (0.5, 0.5, 0.5, 1.0)
VISIBLE_GROUPS = (0, 1, 2)  # groups MuJoCo's viewer shows by default
INFINITE_PLANE_HALF_M = 5.0  # a plane of size 0 is infinite in MuJoCo; draw it this large
# Region colours shown in the viewer: the compiler's translucent yellow/blue, kept as compiled.
ROLE_OBSTACLE = "obstacle"
ROLE_OBJECT_REGION = "object_region"
ROLE_GOAL_REGION = "goal_region"
REGION_ROLES = (ROLE_OBJECT_REGION, ROLE_GOAL_REGION)
# The mocap body's marker geoms (Fetch: translucent 2 m axes): the controller's target, not a part.
ROLE_MOCAP = "mocap"
MJCF_PLACEHOLDER = "//unnamed"  # dm_control's names for unnamed elements: shown as "geom 22"


@dataclass(frozen=True, eq=False)
class Primitive:
    """Common fields: a viser node name, what it is, where it is, how it looks.

    name: viser scene path ('/stage/geom/obstacle0'); label: the MuJoCo name (or 'geom 3');
    role: robot | table | object | goal | obstacle | object_region | goal_region | floor | mocap
    | other;
    position: (3,) Fetch world, metres; wxyz: unit quaternion (w, x, y, z);
    color: (r, g, b) floats in [0, 1]; opacity: alpha in [0, 1];
    source: ('geom' | 'site', MuJoCo id), to re-pose it from another mjData (rollouts).
    """

    name: str
    label: str
    role: str
    position: tuple[float, float, float]
    wxyz: tuple[float, float, float, float]
    color: tuple[float, float, float]
    opacity: float
    source: tuple[str, int]


@dataclass(frozen=True, eq=False)
class Box(Primitive):
    """A box; dimensions are FULL extents (width, depth, height) along its own axes, metres."""

    dimensions: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True, eq=False)
class Mesh(Primitive):
    """A triangle mesh with vertices in its own frame (metres), placed by position/wxyz."""

    mesh: trimesh.Trimesh | None = None


@dataclass(frozen=True)
class ObstacleInfo:
    """An obstacle as the side panel lists it: FULL size, centre in the table frame, yaw, metres/degrees."""

    name: str
    size_m: tuple[float, float, float]
    center_table_m: tuple[float, float, float]
    yaw_deg: float

    def describe(self) -> str:
        s = " x ".join(f"{v:.3f}" for v in self.size_m)
        c = ", ".join(f"{v:+.3f}" for v in self.center_table_m)
        return f"{self.name}: {s} m at ({c}) yaw {self.yaw_deg:g} deg"


def rgba_to_color(rgba) -> tuple[tuple[float, float, float], float]:
    """MuJoCo rgba (floats 0-1) -> ((r, g, b) Python floats 0-1, opacity)."""
    r, g, b, a = (float(v) for v in rgba)
    for v in (r, g, b, a):
        if not 0.0 <= v <= 1.0:
            raise ValueError(f"rgba values must be floats in [0, 1], got {tuple(rgba)}")
    return (r, g, b), a


def half_to_full(size) -> tuple[float, float, float]:
    """MuJoCo box half sizes -> viser FULL extents, metres."""
    return tuple(2.0 * float(v) for v in size[:3])


def mat_to_wxyz(xmat) -> tuple[float, float, float, float]:
    """Rotation matrix (9,) or (3, 3), row-major as in mjData -> unit quaternion (w, x, y, z), w >= 0."""
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.asarray(xmat, dtype=float).reshape(9))
    if q[0] < 0:
        q = -q  # same rotation; one sign makes results comparable
    return tuple(float(v) for v in q)


def yaw_deg_of(wxyz) -> float:
    """Yaw about +z (degrees) of a quaternion that only turns about +z."""
    w, _, _, z = wxyz
    return round(math.degrees(2.0 * math.atan2(z, w)), 6)


def _node_name(kind: str, label: str) -> str:
    return f"/{kind}/" + re.sub(r"[^A-Za-z0-9_.-]", "_", label)


def _effective_rgba(rgba, matid: int, mat_rgba) -> np.ndarray:
    # MuJoCo's rule: a material colours the element unless its own rgba was changed from the default.
    if matid >= 0 and np.allclose(rgba, MUJOCO_DEFAULT_RGBA):
        return mat_rgba[matid]
    return rgba


def _role(model: mujoco.MjModel, kind: str, idx: int, name: str, obstacles: set[str]) -> str:
    if kind == "site":
        return {OBJECT_REGION_SITE: ROLE_OBJECT_REGION, GOAL_REGION_SITE: ROLE_GOAL_REGION}.get(
            name, "goal" if name == "target0" else ("robot" if is_robot_name(name) else "other")
        )
    body_id = int(model.geom_bodyid[idx])
    body = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body_id) or ""
    if int(model.body_mocapid[body_id]) >= 0:
        return ROLE_MOCAP
    if name in obstacles:
        return ROLE_OBSTACLE
    if name == "object0":
        return "object"
    if body == "table0":
        return "table"
    if int(model.geom_type[idx]) == int(mujoco.mjtGeom.mjGEOM_PLANE):
        return "floor"
    return "robot" if is_robot_name(body) or is_robot_name(name) else "other"


def _shape_mesh(model: mujoco.MjModel, gtype: int, size, dataid: int) -> trimesh.Trimesh | None:
    """The shape of a non-box geom/site as a mesh in its own frame (None: not drawable)."""
    t = mujoco.mjtGeom
    if gtype == int(t.mjGEOM_MESH):
        v0, nv = int(model.mesh_vertadr[dataid]), int(model.mesh_vertnum[dataid])
        f0, nf = int(model.mesh_faceadr[dataid]), int(model.mesh_facenum[dataid])
        return trimesh.Trimesh(
            vertices=np.array(model.mesh_vert[v0 : v0 + nv], dtype=float),
            faces=np.array(model.mesh_face[f0 : f0 + nf], dtype=np.int64),
            process=False,
        )
    if gtype == int(t.mjGEOM_SPHERE):
        return trimesh.creation.icosphere(subdivisions=2, radius=float(size[0]))
    if gtype == int(t.mjGEOM_ELLIPSOID):
        m = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
        m.apply_scale(np.asarray(size[:3], dtype=float))
        return m
    if gtype == int(t.mjGEOM_CAPSULE):
        return trimesh.creation.capsule(height=2.0 * float(size[1]), radius=float(size[0]), count=[12, 12])
    if gtype == int(t.mjGEOM_CYLINDER):
        return trimesh.creation.cylinder(radius=float(size[0]), height=2.0 * float(size[1]), sections=24)
    if gtype == int(t.mjGEOM_PLANE):
        hx = float(size[0]) or INFINITE_PLANE_HALF_M
        hy = float(size[1]) or INFINITE_PLANE_HALF_M
        verts = np.array([[-hx, -hy, 0.0], [hx, -hy, 0.0], [hx, hy, 0.0], [-hx, hy, 0.0]])
        return trimesh.Trimesh(vertices=verts, faces=np.array([[0, 1, 2], [0, 2, 3]]), process=False)
    return None  # heightfields, SDFs: not used by coher-kit scenes


def _name(model: mujoco.MjModel, obj, idx: int) -> str:
    name = mujoco.mj_id2name(model, obj, idx) or ""
    return "" if name.startswith(MJCF_PLACEHOLDER) else name


def _elements(model: mujoco.MjModel):
    """(kind, id, name, type, size, rgba, group, dataid) of every geom and site."""
    for g in range(model.ngeom):
        name = _name(model, mujoco.mjtObj.mjOBJ_GEOM, g)
        rgba = _effective_rgba(model.geom_rgba[g], int(model.geom_matid[g]), model.mat_rgba)
        yield "geom", g, name, int(model.geom_type[g]), model.geom_size[g], rgba, int(model.geom_group[g]), int(model.geom_dataid[g])
    for s in range(model.nsite):
        name = _name(model, mujoco.mjtObj.mjOBJ_SITE, s)
        rgba = _effective_rgba(model.site_rgba[s], int(model.site_matid[s]), model.mat_rgba)
        yield "site", s, name, int(model.site_type[s]), model.site_size[s], rgba, int(model.site_group[s]), -1


def pose_of(data: mujoco.MjData, source: tuple[str, int]) -> tuple[tuple[float, float, float], tuple]:
    """(position, wxyz) of a geom or site in a posed mjData, Fetch world frame."""
    kind, idx = source
    xpos, xmat = (data.geom_xpos, data.geom_xmat) if kind == "geom" else (data.site_xpos, data.site_xmat)
    return tuple(float(v) for v in xpos[idx]), mat_to_wxyz(xmat[idx])


def primitives(
    model: mujoco.MjModel, data: mujoco.MjData | None = None, obstacle_names=(), prefix: str = ""
) -> list[Primitive]:
    """Every visible geom and site of a compiled model as Box/Mesh primitives.

    data: a posed state (default: the model's qpos0 after mj_forward); obstacle_names: geom names
    that are obstacles (the stage's); prefix: prepended to every node name (e.g. '/stage_2').
    Hidden: elements outside MuJoCo's default visible groups and fully transparent ones.
    """
    if data is None:
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
    obstacles = set(obstacle_names)
    missing = obstacles - {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in range(model.ngeom)}
    if missing:
        raise ValueError(f"obstacles not in the compiled model: {', '.join(sorted(missing))}")
    out: list[Primitive] = []
    for kind, idx, name, gtype, size, rgba, group, dataid in _elements(model):
        color, opacity = rgba_to_color(rgba)
        if group not in VISIBLE_GROUPS or opacity <= 0.0:
            continue
        label = name or f"{kind} {idx}"
        common = dict(
            name=prefix + _node_name(kind, name or f"{kind}_{idx}"),
            label=label,
            role=_role(model, kind, idx, name, obstacles),
            color=color,
            opacity=opacity,
            source=(kind, idx),
        )
        position, wxyz = pose_of(data, (kind, idx))
        if gtype == int(mujoco.mjtGeom.mjGEOM_BOX):
            out.append(Box(position=position, wxyz=wxyz, dimensions=half_to_full(size), **common))
            continue
        mesh = _shape_mesh(model, gtype, size, dataid)
        if mesh is not None:
            out.append(Mesh(position=position, wxyz=wxyz, mesh=mesh, **common))
    return out


def obstacle_infos(prims: list[Primitive], table_origin_m=FETCH_WORLD_FROM_TABLE_M) -> list[ObstacleInfo]:
    """The obstacles among the primitives, as the side panel lists them (table frame).

    table_origin_m: the table-top centre in the scene's world frame (coher_kit.frames.world_from_table_m).
    """
    rows = []
    for p in prims:
        if p.role == ROLE_OBSTACLE and isinstance(p, Box):
            centre = tuple(round(a - b, 6) for a, b in zip(p.position, table_origin_m))
            rows.append(ObstacleInfo(p.label, tuple(round(v, 6) for v in p.dimensions), centre, yaw_deg_of(p.wxyz)))
    return rows


def moving(model: mujoco.MjModel, prims: list[Primitive]) -> list[Primitive]:
    """Primitives attached to a body that can move (robot links, the cube): re-posed in rollouts."""
    out = []
    for p in prims:
        kind, idx = p.source
        body = int(model.geom_bodyid[idx] if kind == "geom" else model.site_bodyid[idx])
        # weldid 0 = welded to the world (static); mocap bodies move only by the controller.
        if int(model.body_weldid[body]) != 0 or int(model.body_mocapid[body]) >= 0:
            out.append(p)
    return out
