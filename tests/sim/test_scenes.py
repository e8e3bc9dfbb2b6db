"""The compiled scenes under scenes/ are current, load in plain MuJoCo and simulate cleanly."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from coher_kit.curriculum.loader import load_curriculum
from coher_kit.sim.export import ASSETS_DIR, SCENE_FILE, render_scenes

REPO = Path(__file__).resolve().parents[2]
SHIPPED = sorted((REPO / "curricula").glob("*.yaml"))
SCENES = REPO / "scenes"


def _refresh(f: Path) -> str:
    return f"coher-kit compile curricula/{f.name} --out scenes"


@pytest.mark.parametrize("file", SHIPPED, ids=lambda p: p.stem)
def test_scenes_are_current(file):
    expected = render_scenes(load_curriculum(file))
    stale = [rel for rel, data in expected.items() if not (SCENES / rel).is_file() or (SCENES / rel).read_bytes() != data]
    assert not stale, f"scenes/ is stale for {file.name} ({stale[:3]}); refresh with: {_refresh(file)}"
    cur_dir = {Path(rel).parts[0] for rel in expected if not rel.startswith(ASSETS_DIR)}.pop()
    on_disk = {p.relative_to(SCENES).as_posix() for p in (SCENES / cur_dir).rglob(SCENE_FILE)}
    extra = on_disk - set(expected)
    assert not extra, f"scenes/{cur_dir} has stages the curriculum no longer has: {sorted(extra)}"


def test_meshes_are_stored_once():
    meshes = [p.name for p in SCENES.rglob("*.stl")]
    assert meshes and len(meshes) == len(set(meshes))
    assert all(p.parent == SCENES / ASSETS_DIR for p in SCENES.rglob("*.stl"))


def _scene_files():
    return sorted(SCENES.glob(f"*/stage_*/{SCENE_FILE}"))


@pytest.mark.parametrize("path", _scene_files(), ids=lambda p: f"{p.parts[-3]}/{p.parts[-2]}")
def test_scene_steps_one_second_without_warnings(path):
    """Menagerie-style: plain from_xml_path, 1 s of random finger control and mocap motion."""
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    mujoco.mj_forward(m, d)
    grip = m.body("robot0:gripper_link").id
    d.mocap_pos[0] = d.xpos[grip]
    d.mocap_quat[0] = d.xquat[grip]
    lo, hi = m.actuator_ctrlrange.T if m.nu else (np.zeros(0), np.zeros(0))
    steps = int(round(1.0 / m.opt.timestep))
    for k in range(steps):
        if k % 20 == 0:
            d.mocap_pos[0] += rng.uniform(-0.01, 0.01, 3)
            d.ctrl[:] = rng.uniform(lo, hi)
        mujoco.mj_step(m, d)
    assert d.time == pytest.approx(1.0)
    warnings = {mujoco.mjtWarning(i).name: int(d.warning[i].number) for i in range(len(d.warning)) if d.warning[i].number}
    assert not warnings, f"{path}: MuJoCo warnings {warnings}"
    assert np.all(np.isfinite(d.qpos))
