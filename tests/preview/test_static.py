"""Serverless outputs: MuJoCo thumbnails (offscreen) and the self-contained HTML page."""

from __future__ import annotations

import base64
import os
import re
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from coher_kit.curriculum.loader import load_curriculum
from coher_kit.preview import static
from coher_kit.preview.stages import build_all
from tests.preview.browser import magenta_pixels

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def push_scenes():
    return build_all(load_curriculum(REPO / "curricula" / "push.yaml"))


def test_thumbnails_show_the_obstacles_of_each_stage(push_scenes):
    counts = [magenta_pixels(static.render_thumbnail(s, size=(160, 120))) for s in (push_scenes[0], push_scenes[3])]
    assert counts[0] == 0 and counts[1] > 100, counts


def test_write_pngs_one_file_per_stage(tmp_path):
    cur = load_curriculum(REPO / "curricula" / "reach_wall.yaml")
    paths = static.write_pngs(cur, tmp_path / "thumbs")
    assert [p.name for p in paths] == ["reach_wall_stage_0.png", "reach_wall_stage_1.png"]
    img = Image.open(paths[1])
    assert img.size == static.THUMB_SIZE and img.mode == "RGB"
    assert np.asarray(img).std() > 10  # a picture, not a blank frame
    assert [p.name for p in static.write_pngs(cur, tmp_path / "one", only=1)] == ["reach_wall_stage_1.png"]
    old = os.umask(0o022)
    try:  # files to share (README, reports): the usual permissions, not the temp file's 0600
        (path,) = static.write_pngs(cur, tmp_path / "perm", only=0)
    finally:
        os.umask(old)
    assert path.stat().st_mode & 0o777 == 0o644


def test_html_page_embeds_the_scene(tmp_path):
    cur = load_curriculum(REPO / "curricula" / "reach_wall.yaml")
    out = static.write_html(cur, tmp_path / "page.html")
    text = out.read_text()
    assert text.lstrip().lower().startswith("<!doctype html")
    nodes = scene_nodes(text)
    for stage in (0, 1):  # every stage with the robot's meshes, the table, and its goal region
        assert {f"/stage_{stage}/geom/robot0_gripper_link", f"/stage_{stage}/geom/robot0_base_link",
                f"/stage_{stage}/site/goal_region"} <= nodes
    assert "/stage_1/geom/wall" in nodes and "/stage_0/geom/wall" not in nodes  # the wall comes with stage 1


def scene_nodes(html: str) -> set[str]:
    """The scene-node names in a page's embedded viser recording (an 8-byte header, then zstd)."""
    import zstandard  # viser's own dependency, used by it to pack the recording

    data = re.search(r'window.__VISER_EMBED_DATA__="([A-Za-z0-9+/=]+)"', html)
    assert data is not None, "no embedded scene"
    raw = zstandard.ZstdDecompressor().decompress(base64.b64decode(data.group(1))[8:], max_output_size=1 << 28)
    return {m.decode() for m in re.findall(rb"/stage_\d+/[A-Za-z0-9_/]+", raw)}

