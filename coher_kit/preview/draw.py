"""Draw convert.Primitive lists into a viser scene; keep nodes that did not change between stages.

A stage switch re-sends only what differs (an added obstacle, a resized table); the robot meshes,
the heaviest part, are uploaded once. Poses of moving parts are updated in place during rollouts.
"""

from __future__ import annotations

import hashlib
import threading

import numpy as np

from coher_kit.preview import convert

OBSTACLE_LABEL_LIFT_M = 0.03  # label this far above an obstacle's top face


def _geometry_key(p: convert.Primitive) -> tuple:
    if isinstance(p, convert.Box):
        return ("box", p.dimensions, p.color, p.opacity)
    digest = hashlib.sha1(np.ascontiguousarray(p.mesh.vertices, dtype=np.float32).tobytes())
    digest.update(np.ascontiguousarray(p.mesh.faces, dtype=np.int32).tobytes())
    return ("mesh", digest.hexdigest(), p.color, p.opacity)


def obstacle_label(p: convert.Box) -> str:
    """Hover-free name tag shown above an obstacle: name and FULL size in metres."""
    return f"{p.label} " + " x ".join(f"{v:.2f}" for v in p.dimensions) + " m"


class SceneDrawer:
    """Owns the viser nodes under one root path (e.g. '/stage' or '/stage_2').

    hidden_roles: roles drawn invisible (default: the mocap marker, which MuJoCo's own viewer draws
    as 2 m translucent axes across the scene).
    """

    def __init__(self, scene, root: str = "/stage", hidden_roles=(convert.ROLE_MOCAP,)):
        self.scene = scene
        self.root = root
        self._nodes: dict[str, tuple[tuple, object]] = {}  # name -> (geometry key, handle)
        self._labels: dict[str, object] = {}
        self._roles: dict[str, str] = {}
        self._hidden_roles: set[str] = set(hidden_roles)
        self._lock = threading.RLock()

    def _add(self, name: str, p: convert.Primitive):
        visible = p.role not in self._hidden_roles
        if isinstance(p, convert.Box):
            return self.scene.add_box(
                name, color=p.color, dimensions=p.dimensions, opacity=p.opacity if p.opacity < 1 else None,
                position=p.position, wxyz=p.wxyz, visible=visible,
            )
        return self.scene.add_mesh_simple(
            name, vertices=np.asarray(p.mesh.vertices, dtype=np.float32), faces=np.asarray(p.mesh.faces, dtype=np.uint32),
            color=p.color, opacity=p.opacity if p.opacity < 1 else None,
            position=p.position, wxyz=p.wxyz, visible=visible,
        )

    def sync(self, prims) -> None:
        """Make the scene show exactly these primitives (re-using unchanged nodes)."""
        with self._lock:
            wanted = {self.root + p.name: p for p in prims}
            for name in list(self._nodes):
                if name not in wanted:
                    self._nodes.pop(name)[1].remove()
                    self._roles.pop(name, None)
            for name, p in wanted.items():
                key = _geometry_key(p)
                old = self._nodes.get(name)
                if old is not None and old[0] == key:
                    old[1].position, old[1].wxyz = p.position, p.wxyz
                    old[1].visible = p.role not in self._hidden_roles
                else:
                    if old is not None:
                        old[1].remove()
                    self._nodes[name] = (key, self._add(name, p))
                self._roles[name] = p.role
            self._sync_labels([p for p in prims if p.role == convert.ROLE_OBSTACLE])

    def _sync_labels(self, obstacles) -> None:
        for handle in self._labels.values():
            handle.remove()
        self._labels = {}
        for p in obstacles:
            top = (p.position[0], p.position[1], p.position[2] + p.dimensions[2] / 2 + OBSTACLE_LABEL_LIFT_M)
            name = f"{self.root}/labels{p.name}"
            self._labels[name] = self.scene.add_label(name, obstacle_label(p), position=top, anchor="bottom-center")

    def set_role_visible(self, roles, visible: bool) -> None:
        """Show or hide every node of the given roles (e.g. the sampling regions)."""
        with self._lock:
            (self._hidden_roles.difference_update if visible else self._hidden_roles.update)(set(roles))
            for name, (_, handle) in self._nodes.items():
                if self._roles.get(name) in roles:
                    handle.visible = visible

    def update_poses(self, data, prims) -> None:
        """Move the given primitives' nodes to their poses in a new mjData (rollout frames)."""
        with self._lock:
            for p in prims:
                node = self._nodes.get(self.root + p.name)
                if node is not None:
                    node[1].position, node[1].wxyz = convert.pose_of(data, p.source)

    def node_names(self) -> list[str]:
        return sorted(self._nodes)
