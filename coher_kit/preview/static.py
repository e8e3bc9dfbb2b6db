"""Serverless outputs of the preview: one self-contained HTML page of all stages, PNG thumbnails.

The HTML page is viser's own scene serialisation (`scene.as_html()`: the viser client with the
scene embedded), so it opens from disk or a report without any server. Stages stand side by
side along +y, each under a label. Thumbnails are rendered offscreen by MuJoCo itself
(MUJOCO_GL=egl on headless machines).
"""

from __future__ import annotations

import io
from pathlib import Path

import mujoco
import numpy as np

from coher_kit._fs import write_atomic
from coher_kit.curriculum.models import Curriculum
from coher_kit.frames import FETCH_WORLD_FROM_TABLE_M
from coher_kit.preview.draw import SceneDrawer
from coher_kit.preview.server import quiet
from coher_kit.preview.stages import StageScene, build_all
from coher_kit.sim.compiler import check_stage_index

HTML_STAGE_SPACING_M = 1.6  # along +y between neighbouring stages (the table is 0.7 m deep)
HTML_LABEL_HEIGHT_M = 0.75  # stage titles float this far above the table top
TABLE_CENTRE_WORLD = FETCH_WORLD_FROM_TABLE_M  # Fetch world position of the table-top centre
THUMB_SIZE = (480, 360)  # width, height in pixels
# Free camera of the thumbnails: same side as the browser's initial view (goal side, above).
THUMB_CAMERA = dict(lookat=(1.15, 0.75, 0.55), distance=2.1, azimuth=130.0, elevation=-30.0)


def stage_offset(index: int) -> tuple[float, float, float]:
    """Where stage `index` is drawn in the HTML page, relative to its real position, metres."""
    return (0.0, index * HTML_STAGE_SPACING_M, 0.0)


def html_page(scenes: list[StageScene], title: str) -> str:
    """A standalone HTML document showing every stage (viser client + serialised scene)."""
    import viser  # the page is built by a short-lived loopback server, never exposed

    with quiet():
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        server.scene.set_up_direction("+z")
        mid = stage_offset(len(scenes) - 1)[1] / 2.0
        centre = scenes[0].table_origin_m if scenes else TABLE_CENTRE_WORLD
        # From in front of the tables (+x, facing the robots): the stages read left to right.
        server.initial_camera.position = (centre[0] + 1.0 + 0.3 * len(scenes), centre[1] + mid, centre[2] + 2.0)
        server.initial_camera.look_at = (centre[0], centre[1] + mid, centre[2] + 0.05)
        for scene in scenes:
            root = f"/stage_{scene.index}"
            server.scene.add_frame(root, show_axes=False, position=stage_offset(scene.index))
            SceneDrawer(server.scene, root=root).sync(scene.prims)
            top = (centre[0], centre[1], centre[2] + HTML_LABEL_HEIGHT_M)
            server.scene.add_label(f"{root}/title", f"stage {scene.title} (delta {scene.delta:g})",
                                   position=top, anchor="bottom-center")
        return server.scene.as_html()
    finally:
        with quiet():
            server.stop()


def _selected(curriculum: Curriculum, only: int | None) -> list[StageScene]:
    scenes = build_all(curriculum)
    return scenes if only is None else [scenes[check_stage_index(curriculum, only)]]


def write_html(curriculum: Curriculum, out: Path, only: int | None = None) -> Path:
    """Write the static page of every stage (or only one) to `out` (atomically)."""
    page = html_page(_selected(curriculum, only), curriculum.name)
    return write_atomic(Path(out), page.encode())


def render_thumbnail(scene: StageScene, size=THUMB_SIZE) -> np.ndarray:
    """(height, width, 3) uint8 image of a stage from the thumbnail camera (MuJoCo offscreen)."""
    width, height = size
    model = scene.model
    # The offscreen buffer must hold the image; the compiled Fetch scene asks for less by default.
    model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), width)
    model.vis.global_.offheight = max(int(model.vis.global_.offheight), height)
    camera = mujoco.MjvCamera()
    camera.type = int(mujoco.mjtCamera.mjCAMERA_FREE)
    # THUMB_CAMERA is given for the Fetch world; the same view of the table in the scene's frame
    camera.lookat[:] = np.add(np.subtract(THUMB_CAMERA["lookat"], TABLE_CENTRE_WORLD), scene.table_origin_m)
    camera.distance, camera.azimuth, camera.elevation = (
        THUMB_CAMERA["distance"], THUMB_CAMERA["azimuth"], THUMB_CAMERA["elevation"])
    with mujoco.Renderer(model, height=height, width=width) as renderer:
        renderer.update_scene(scene.data, camera=camera)
        return renderer.render().copy()


def png_bytes(image: np.ndarray) -> bytes:
    """PNG file contents of an (h, w, 3) uint8 image."""
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(image).save(buf, format="PNG", optimize=True)
    return buf.getvalue()


def write_pngs(curriculum: Curriculum, out_dir: Path, only: int | None = None) -> list[Path]:
    """Write `<curriculum>_stage_<i>.png` for every stage (or only one) into out_dir; returns the paths."""
    paths = []
    for scene in _selected(curriculum, only):
        path = Path(out_dir) / f"{curriculum.name}_stage_{scene.index}.png"
        paths.append(write_atomic(path, png_bytes(render_thumbnail(scene))))
    return paths
