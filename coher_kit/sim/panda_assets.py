"""The Franka Panda scene: gymnasium-robotics' Panda arm and hand under a top level of our own.

Source of the robot: `gymnasium_robotics/envs/assets/kitchen_franka/franka_assets/` of
gymnasium-robotics 1.4.2 (`chain.xml`: links, joints, limits, inertias; `assets.xml`: defaults
and meshes), itself derived from github.com/vikashplus/franka (Vikash Kumar), Apache License 2.0.
The package ships no top level for it (its env's own `franka_panda.xml` is missing from the
wheel), so this module writes one with dm_control.mjcf, laid out like gymnasium-robotics' Fetch
scenes so that the compiler, the env and the viewer treat both robots alike:

* world frame = Panda base frame (`panda0_link0` at the origin, +z along joint 1), as in the
  COHER authors' FrankaPickAndPlace-v1; the table top is the plane z = 0 (coher_kit.frames);
* `robot0:mocap` welded to `robot0:gripper_link`, a frame between the fingertips whose axes are
  Fetch's gripper axes (local +x along the hand's approach direction, +y the fingers' opening
  direction), so Fetch's fixed gripper quaternion (1, 0, 1, 0) points the grasp straight down;
* `robot0:grip` site at that frame (the TCP the observation reports); `table0`, `object0`,
  `target0`, `floor0`, `light0` as in Fetch's pick_and_place.xml;
* no arm actuators (the mocap weld moves the arm, as in Fetch and in the authors' Franka env);
  the two finger position actuators of `actuator.xml`, stiffer (see FINGER_KP) so that the
  closed hand holds the curriculum's 2 kg cube.

Meshes are attached with mjcf.Asset under unique names (`panda_<link>_vis/col.stl`) so that the
visual and collision meshes of a link, which share a file name in the package, never collide in
the shared `scenes/assets/` folder.
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import TYPE_CHECKING

from lxml import etree

from coher_kit.curriculum import fetch_assets

if TYPE_CHECKING:  # dm_control loads MuJoCo: imported where a scene is built, not for scene_names
    from dm_control import mjcf

ROBOT_SOURCE_TEXT = "robot_source"  # the custom text that carries SOURCE into every compiled scene
SOURCE = (
    "Franka Panda from gymnasium-robotics 1.4.2 (envs/assets/kitchen_franka/franka_assets, derived from "
    "github.com/vikashplus/franka by Vikash Kumar, Apache License 2.0); top level by coher-kit"
)
BASE_BODY = "panda0_link0"
HAND_BODY = "panda0_link7"
FINGER_JOINTS = ("robot:panda0_finger_joint1", "robot:panda0_finger_joint2")
ARM_JOINTS = tuple(f"robot:panda0_joint{i}" for i in range(1, 8))
# The grip frame in panda0_link7: on the hand's axis, at the middle of the finger pads
# (finger bodies at z = 0.1654, pads from 0.035 to 0.0875 above them): a cube held centred.
GRIP_POS_IN_HAND_M = (0.0, 0.0, 0.24)
# Rotation of the grip frame in panda0_link7 (w, x, y, z): local x = the hand's +z (approach),
# local y = the fingers' slide axis (the finger bodies are turned -45 deg about z), signed so that
# the grasp-down pose has joint 7 near the middle of its range.
GRIP_QUAT_IN_HAND = (0.27059805, 0.65328148, -0.27059805, 0.65328148)
# Finger actuators: actuator.xml's position servos (ctrlrange 0..0.04 m, force limit 70 N, the
# Franka Hand's continuous force) with kp raised from 500 so the limit is reached within 1.5 cm of
# travel: closed on a 5 cm cube each finger presses with the full 70 N.
FINGER_KP = 5000.0
FINGER_FORCE_N = 70.0
# Arm joint damping (N m s / rad): chain.xml's 100 / 10 are tuned for its joint servos; under the
# mocap weld they slow the hand below Fetch's 5 cm per 0.04 s step.
ARM_DAMPING = 2.0
# Finger pad contacts: chain.xml's soft solimp (0.8, 0.9) lets a held 2 kg cube creep down the pads
# (about 0.5 mm per step); Fetch's robot geoms' stiffer values hold it.
FINGER_SOLIMP = (0.99, 0.99, 0.001)
FINGER_SOLREF = (0.01, 1.0)
IMPRATIO = 10.0
# Joint limits as stiff as Fetch's finger limits: with MuJoCo's default soft limits the weld pulls
# joint 4 about 1 degree past its stop in random rollouts.
LIMIT_SOLREF = (0.005, 1.0)
LIMIT_SOLIMP = (0.99, 0.999, 0.001)
WELD_SOLREF = (0.02, 1.0)  # gymnasium-robotics' Fetch weld
WELD_SOLIMP = (0.9, 0.95, 0.001)


def franka_dir() -> Path:
    """`kitchen_franka/franka_assets` of the installed gymnasium-robotics."""
    d = fetch_assets.assets_root() / "kitchen_franka" / "franka_assets"
    if not (d / "chain.xml").is_file():
        raise FileNotFoundError(f"{fetch_assets.ERR_NO_ROBOTICS}; missing {d / 'chain.xml'}")
    return d


@functools.lru_cache(maxsize=1)
def _robot_xml() -> tuple[bytes, tuple[tuple[str, str, str, tuple[float, ...] | None], ...]]:
    """(MJCF text with the package's defaults and the arm chain, mesh list (name, sub, file, scale))."""
    d = franka_dir()
    assets = etree.parse(str(d / "assets.xml")).getroot()
    chain = etree.parse(str(d / "chain.xml")).getroot()
    top = etree.Element("mujoco", model="panda")
    for child in assets:
        if child.tag == "default":
            top.append(child)
    world = etree.SubElement(top, "worldbody")
    for child in chain:
        world.append(child)
    etree.strip_tags(top, etree.Comment)
    meshes = []
    for m in assets.iter("mesh"):
        sub, file = m.get("file").split("/")
        scale = tuple(float(v) for v in m.get("scale").split()) if m.get("scale") else None
        meshes.append((m.get("name"), sub, file, scale))
    return etree.tostring(top), tuple(meshes)


@functools.lru_cache(maxsize=None)
def _mesh_bytes(sub: str, file: str) -> bytes:
    return (franka_dir() / "meshes" / sub / file).read_bytes()


def _add_meshes(root: mjcf.RootElement, meshes) -> None:
    from dm_control import mjcf

    for name, sub, file, scale in meshes:
        kind = "col" if sub == "collision" else "vis"
        asset = mjcf.Asset(_mesh_bytes(sub, file), ".stl", f"panda_{Path(file).stem}_{kind}")
        kw = {"scale": scale} if scale else {}
        root.asset.add("mesh", name=name, file=asset, **kw)


def _add_scene(root: mjcf.RootElement, task: str) -> None:
    """Fetch's scene around the robot, in the Panda base frame (table top at z = 0)."""
    for name, rgba in (("floor_mat", (0.2, 0.2, 0.2, 1)), ("table_mat", (0.93, 0.93, 0.93, 1)),
                       ("block_mat", (0.2, 0.2, 0.2, 1))):  # gymnasium-robotics' fetch/shared.xml
        root.asset.add("material", name=name, specular=0, shininess=0.5, reflectance=0, rgba=rgba)
    wb = root.worldbody
    wb.add("geom", name="floor0", type="plane", pos=(0.4, 0.0, -0.4), size=(0.85, 0.7, 1.0), condim=3,
           material="floor_mat")
    wb.add("body", name="floor0", pos=(0.4, 0.0, -0.4)).add(
        "site", name="target0", pos=(0.0, 0.0, 0.5), size=(0.02, 0.02, 0.02), rgba=(1, 0, 0, 1), type="sphere"
    )
    # The base stands on the table-top plane; a visual stand carries it down to the floor.
    wb.add("geom", name="panda_stand", type="box", pos=(0.0, 0.0, -0.2), size=(0.11, 0.11, 0.2),
           rgba=(0.3, 0.3, 0.3, 1), contype=0, conaffinity=0)
    mocap = wb.add("body", name="robot0:mocap", mocap=True, pos=(0.0, 0.0, 0.0))
    for size, alpha in (((0.005, 0.005, 0.005), 0.7), ((1, 0.005, 0.005), 0.1), ((0.005, 1, 0.001), 0.1),
                        ((0.005, 0.005, 1), 0.1)):
        mocap.add("geom", type="box", size=size, rgba=(0, 0.5, 0, alpha), contype=0, conaffinity=0)
    # Table and cube: the compiler sets their sizes, mass and position from the curriculum.
    wb.add("body", name="table0", pos=(0.4, 0.0, -0.2)).add(
        "geom", type="box", size=(0.25, 0.35, 0.2), mass=2000, material="table_mat"
    )
    if task != "reach":
        obj = wb.add("body", name="object0", pos=(0.025, 0.025, 0.025))
        obj.add("joint", name="object0:joint", type="free", damping=0.01)
        obj.add("geom", name="object0", type="box", size=(0.025, 0.025, 0.025), condim=3, material="block_mat", mass=2)
        obj.add("site", name="object0", size=(0.02, 0.02, 0.02), rgba=(1, 0, 0, 1), type="sphere")
    wb.add("light", name="light0", directional=True, ambient=(0.2, 0.2, 0.2), diffuse=(0.8, 0.8, 0.8),
           specular=(0.3, 0.3, 0.3), castshadow=False, pos=(0, 0, 4), dir=(0, 0, -1))


def panda_root(task: str) -> mjcf.RootElement:
    """A fresh MJCF model of the Panda at the origin with Fetch's scene parts (see module doc)."""
    from dm_control import mjcf

    xml, meshes = _robot_xml()
    root = mjcf.from_xml_string(xml)
    root.compiler.angle = "radian"
    root.option.timestep = 0.002
    root.option.flag.warmstart = "enable"
    # Elliptic friction cones with a stiff frictional impedance: a 2 kg cube held at the Hand's
    # 70 N no longer creeps down the pads (pyramidal cones at impratio 1: about 0.2 mm per step).
    root.option.cone = "elliptic"
    root.option.impratio = IMPRATIO
    root.custom.add("text", name=ROBOT_SOURCE_TEXT, data=SOURCE)
    _add_meshes(root, meshes)
    for cls in ("panda_arm", "panda_forearm"):
        root.default.find("default", cls).joint.damping = ARM_DAMPING
    panda = root.default.find("default", "panda").joint
    panda.solreflimit, panda.solimplimit = LIMIT_SOLREF, LIMIT_SOLIMP
    finger = root.default.find("default", "panda_finger").geom
    finger.solimp, finger.solref = FINGER_SOLIMP, FINGER_SOLREF
    for body in root.find("body", BASE_BODY).find_all("body"):
        body.gravcomp = 1.0  # as the real arm's controller does; keeps the hand from sagging off the weld
    hand = root.find("body", HAND_BODY)
    grip = hand.add("body", name="robot0:gripper_link", pos=GRIP_POS_IN_HAND_M, quat=GRIP_QUAT_IN_HAND)
    grip.add("site", name="robot0:grip", size=(0.01, 0.01, 0.01), rgba=(1, 0, 0, 0.5), group=1)
    _add_scene(root, task)
    root.equality.add("weld", body1="robot0:mocap", body2="robot0:gripper_link", solref=WELD_SOLREF,
                      solimp=WELD_SOLIMP)
    for i, joint in enumerate(FINGER_JOINTS):
        root.actuator.add(
            "position", name=f"robot0:finger{i + 1}", joint=joint, ctrllimited=True, ctrlrange=(0.0, 0.04),
            kp=FINGER_KP, forcelimited=True, forcerange=(-FINGER_FORCE_N, FINGER_FORCE_N),
        )
    return root


# Names panda_root adds around the package's chain (tests/sim/test_panda.py checks the list).
ADDED_NAMES = frozenset({
    "robot0:gripper_link", "robot0:grip", "floor0", "target0", "panda_stand", "robot0:mocap", "table0",
    "object0", "light0",
})


@functools.lru_cache(maxsize=None)
def scene_names(task: str) -> frozenset[str]:
    """Names of the bodies, geoms and sites of the Panda scene (obstacles may not reuse them); read
    with lxml from the package's chain, without loading meshes, so `validate` stays fast."""
    tree = etree.fromstring(_robot_xml()[0])
    chain = {el.get("name") for tag in ("body", "geom", "site") for el in tree.iter(tag) if el.get("name")}
    added = ADDED_NAMES - {"light0"} - ({"object0"} if task == "reach" else set())
    return frozenset(chain | added)
