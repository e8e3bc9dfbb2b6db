"""Byte-stable export of compiled stages, and loading them back into MuJoCo.

Layout under an output directory (the shipped one is `scenes/`):
    assets/<mesh or texture file>          shared by every stage of every curriculum
    <curriculum>/stage_<i>/scene.xml       one MJCF file per stage, meshdir/texturedir -> ../../assets
Floats are written with FLOAT_PRECISION significant digits and auto-generated names are dropped,
so the same curriculum always gives the same bytes (golden-tested in tests/sim/test_scenes.py).
"""

from __future__ import annotations

import re
from pathlib import Path

import mujoco
from dm_control import mjcf
from lxml import etree

from coher_kit._fs import write_atomic
from coher_kit.curriculum.models import Curriculum, slug
from coher_kit.sim.compiler import (
    HASH_TEXT_NAME,
    CompileError,
    compile_stage,
    curriculum_digest,
)
from coher_kit.sim.panda_assets import ROBOT_SOURCE_TEXT

FLOAT_PRECISION = 8  # significant digits; Fetch's own XML uses at most 5
ZERO_THRESHOLD = 1e-12  # |x| below this is written as 0 (no "-1.2e-17" from frame arithmetic)
ASSETS_DIR = "assets"
SCENE_FILE = "scene.xml"

ERR_STALE_SCENE = (
    "{path} was compiled from a different version of curriculum '{name}' (or another stage); "
    "recompile it with: coher-kit compile <curriculum file> --out {out}"
)


def stage_dir(out_dir: Path, curriculum: Curriculum, index: int) -> Path:
    """Directory of one stage's scene under an export root."""
    return Path(out_dir) / slug(curriculum.name) / f"stage_{index}"


def _to_xml(root: mjcf.RootElement, with_hash: bool) -> str:
    return root.to_xml_string(
        precision=FLOAT_PRECISION, zero_threshold=ZERO_THRESHOLD, filename_with_hash=with_hash
    )


def model_from_root(root: mjcf.RootElement) -> mujoco.MjModel:
    """Compile an mjcf root in memory (same XML and precision as the exported file)."""
    return mujoco.MjModel.from_xml_string(_to_xml(root, with_hash=True), assets=root.get_assets())


def scene_xml(root: mjcf.RootElement, assets_rel: str) -> bytes:
    """Exported MJCF text of a stage whose meshes and textures live in `assets_rel` (relative path)."""
    tree = etree.fromstring(_to_xml(root, with_hash=False).encode())
    for el in tree.iter():
        if el.get("name", "").startswith("//unnamed"):
            del el.attrib["name"]  # mjcf's placeholders; MuJoCo does not need them
    compiler = tree.find("compiler")
    compiler.set("meshdir", assets_rel)
    compiler.set("texturedir", assets_rel)
    source = tree.find(f"custom/text[@name='{ROBOT_SOURCE_TEXT}']")
    if source is not None:  # say where the robot model comes from, and its licence, up front
        comment = etree.Comment(f" {source.get('data')} ")
        comment.tail = "\n  "
        tree.insert(0, comment)
    return etree.tostring(tree, pretty_print=True, xml_declaration=False, encoding="utf-8")


def asset_files(root: mjcf.RootElement) -> dict[str, bytes]:
    """{file name: bytes} of every mesh and texture the model references."""
    out: dict[str, bytes] = {}
    for el in root.find_all("mesh") + root.find_all("texture") + root.find_all("hfield"):
        asset = getattr(el, "file", None)
        if asset is not None:
            out[asset.prefix + asset.extension] = asset.contents
    return out


def render_scenes(curriculum: Curriculum, stages: list[int] | None = None) -> dict[str, bytes]:
    """{relative path: bytes} of every file an export writes (the stages' XML and shared assets)."""
    files: dict[str, bytes] = {}
    indices = range(len(curriculum.stages)) if stages is None else stages
    for i in indices:
        root = compile_stage(curriculum, i)
        rel = stage_dir(Path("."), curriculum, i) / SCENE_FILE
        files[rel.as_posix()] = scene_xml(root, "../../" + ASSETS_DIR)
        for name, data in asset_files(root).items():
            files[f"{ASSETS_DIR}/{name}"] = data
    return files


def write_scenes(curriculum: Curriculum, out_dir: Path, stages: list[int] | None = None) -> list[Path]:
    """Export stages (all by default) under out_dir; returns the scene files written."""
    written = []
    for rel, data in render_scenes(curriculum, stages).items():
        path = Path(out_dir) / rel
        if rel.startswith(ASSETS_DIR + "/") and path.is_file() and path.read_bytes() == data:
            continue  # shared asset already there: never duplicated, never rewritten
        write_atomic(path, data)
        if rel.endswith(SCENE_FILE):
            written.append(path)
    return written


def load_scene(path: Path, curriculum: Curriculum, index: int) -> mujoco.MjModel:
    """Load an exported stage and check it was compiled from this curriculum and stage."""
    model = mujoco.MjModel.from_xml_path(str(path))
    tid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TEXT, HASH_TEXT_NAME)
    found = ""
    if tid >= 0:
        adr, size = model.text_adr[tid], model.text_size[tid]
        found = bytes(model.text_data[adr : adr + size - 1]).decode()
    expected = f"sha256={curriculum_digest(curriculum)} stage={index}"
    if found != expected:
        out = re.sub(r"/[^/]+/stage_\d+/" + SCENE_FILE + "$", "", Path(path).as_posix()) or "."
        raise CompileError(ERR_STALE_SCENE.format(path=path, name=curriculum.name, out=out))
    return model
