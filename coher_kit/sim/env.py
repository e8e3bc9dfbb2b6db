"""Fetch-style goal environment over the compiled stages of a curriculum.

Reproduces gymnasium-robotics' Fetch v4 tasks (fetch_env.py, push.py, pick_and_place.py,
reach.py of gymnasium-robotics 1.4.2) step for step: action (dx, dy, dz, gripper) in [-1, 1] with
xyz * 0.05 m added to the gripper's position through the mocap weld at the fixed orientation
quaternion (1, 0, 1, 0), fingers as relative position targets (blocked closed for push and reach),
20 substeps of 0.002 s, the 25-value observation in the Fetch world frame (10 for reach), sparse
reward -(d > threshold) and is_success = d < threshold. What differs is where things come from: the
scene is a compiled curriculum stage, cube and goal are sampled from the curriculum's regions clear
of the obstacles, and episodes are truncated after the curriculum's `episode_steps`.
`robot: panda` runs the same code on coher_kit.sim.panda_assets' Franka Panda (same element
names, same action and observation), in the Panda base frame instead of the Fetch world frame.
"""

from __future__ import annotations

import copy
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import gymnasium
import mujoco
import numpy as np
from gymnasium import spaces

from coher_kit.curriculum.models import Curriculum
from coher_kit.curriculum.sampling import Boxes, PointSampler, describe, stage_samplers
from coher_kit.curriculum.scaling import cube_half_m, grown
from coher_kit.frames import table_to_world, world_from_table_m
from coher_kit.sim import register
from coher_kit.robots import is_robot_name
from coher_kit.sim.compiler import check_stage_index, compile_stage
from coher_kit.sim.export import SCENE_FILE, load_scene, model_from_root, stage_dir

SUBSTEPS = 20
ACTION_SCALE_M = 0.05  # Fetch's "limit maximum change in position"
GRIPPER_QUAT = np.array([1.0, 0.0, 1.0, 0.0])  # fixed end-effector orientation, added as in Fetch
SETTLE_STEPS = 10  # Fetch's set-up: 10 x 20 substeps with the mocap at the start target
# Initial joint values of gymnasium-robotics' push/pick_and_place.py and reach.py.
INITIAL_SLIDES = {"push": (0.405, 0.48, 0.0), "pick_and_place": (0.405, 0.48, 0.0), "reach": (0.4049, 0.48, 0.0)}
SLIDE_JOINTS = ("robot0:slide0", "robot0:slide1", "robot0:slide2")
# Fetch starts the cube at world (1.25, 0.53, 0.4) during set-up: table frame (-0.05, -0.22, 0).
SETTLE_OBJECT_TABLE_M = (-0.05, -0.22, 0.0)
FINGER_JOINTS = ("robot0:l_gripper_finger_joint", "robot0:r_gripper_finger_joint")
# Panda: the set-up starts from Franka's "ready" pose, hand pointing down (this model's joint 6 is
# offset by about -pi/2 from the real robot's), fingers open; the mocap then pulls the hand to the start.
PANDA_ARM_JOINTS = tuple(f"robot:panda0_joint{i}" for i in range(1, 8))
PANDA_INITIAL_ARM = (0.0, -0.785, 0.0, -2.356, 0.0, 0.0, 0.0)
PANDA_FINGER_JOINTS = ("robot:panda0_finger_joint1", "robot:panda0_finger_joint2")
PANDA_SETTLE_STEPS = 25  # from the ready pose the hand needs about 20 steps to reach the start
_EPS4 = 4.0 * float(np.finfo(np.float64).eps)  # gymnasium_robotics.utils.rotations
OPTION_KEYS = ("object_pos", "goal", "grasped")
GRASP_MAX_STEPS = 40  # the scripted grasp of a `grasped` reset: above the cube, down, close
DEFAULT_SIZE = 480
DEFAULT_CAMERA_CONFIG = {"distance": 2.5, "azimuth": 132.0, "elevation": -14.0, "lookat": np.array([1.3, 0.75, 0.55])}
CAMERA_LOOKAT_TABLE_M = (0.0, 0.0, 0.15)  # Fetch's lookat, in the table frame

ERR_OPTIONS = "reset options must be a dict with keys {keys}; got {got}"
ERR_OPTION_VALUE = "reset option '{key}' must be {want} finite numbers (Fetch world frame, metres); got {got!r}"
ERR_REACH_OBJECT = "reset option 'object_pos' is not available: task 'reach' has no cube"
ERR_GRASPED = "reset option 'grasped' needs task 'pick_and_place' (the fingers of '{task}' are blocked); got {got!r}"
ERR_FORCED_BLOCKED = "reset option '{key}' = {pos} touches an obstacle of stage {index} '{stage}'"
ERR_START_BLOCKED = ("stage {index} '{stage}': at the gripper's start {start} (gripper.start_m) the robot's "
                     "'{body}' is inside obstacle '{ob}'")
ERR_NEEDS_RESET = "call reset() before step(): the stage was switched or no episode was started"


@dataclass
class _Sim:
    """One compiled stage with its MuJoCo data, the Fetch set-up state and cached indices."""

    model: mujoco.MjModel
    data: mujoco.MjData
    object_sampler: PointSampler | None
    goal_sampler: PointSampler
    init_time: float = 0.0
    init_qpos: np.ndarray = field(default_factory=lambda: np.zeros(0))
    init_qvel: np.ndarray = field(default_factory=lambda: np.zeros(0))
    initial_gripper_xpos: np.ndarray = field(default_factory=lambda: np.zeros(3))
    height_offset: float = 0.0
    # obstacle name -> (geom id, body id, contype, conaffinity, rgba, half size, body pos) as compiled
    obstacles: dict = field(default_factory=dict)
    hand_geoms: list | None = None  # the hand's collision geoms (hand_extents), found on first use


def _id(m, kind, name):
    i = mujoco.mj_name2id(m, kind, name)
    if i < 0:
        raise ValueError(f"compiled scene has no {kind.name[6:].lower()} named '{name}'")
    return i


def _as_slice(idx: list[int]) -> slice:
    """The slice of consecutive indices (a view; Fetch's finger joints are adjacent)."""
    idx = [int(i) for i in idx]
    if idx != list(range(idx[0], idx[0] + len(idx))):
        raise ValueError(f"compiled scene: expected consecutive joint addresses, got {idx}")
    return slice(idx[0], idx[0] + len(idx))


def mat2euler(mat) -> tuple[float, float, float]:
    """Euler angles of a rotation matrix given as 9 row-major values.

    gymnasium_robotics.utils.rotations.mat2euler for one matrix, on Python floats (numpy element
    access would cost more than the whole formula).
    """
    m00, m01, m02, m10, m11, m12, _, _, m22 = mat
    cy = math.sqrt(m22 * m22 + m12 * m12)
    if cy > _EPS4:
        return (-math.atan2(m12, m22), -math.atan2(-m02, cy), -math.atan2(m01, m00))
    return (0.0, -math.atan2(-m02, cy), -math.atan2(-m10, m11))


def initial_joints(robot: str, task: str) -> tuple[tuple[str, float], ...]:
    """(joint name, value) set before the set-up steps: Fetch's slides, or the Panda's ready pose."""
    if robot == "panda":
        return tuple(zip(PANDA_ARM_JOINTS + PANDA_FINGER_JOINTS, PANDA_INITIAL_ARM + (0.04, 0.04)))
    return tuple(zip(SLIDE_JOINTS, INITIAL_SLIDES[task]))


def compile_models(curriculum: Curriculum, scenes_dir: str | os.PathLike | None = None) -> list[mujoco.MjModel]:
    """Every stage's MjModel: compiled in memory, or loaded (and checked) from an export root."""
    if scenes_dir is None:
        return [model_from_root(compile_stage(curriculum, i)) for i in range(len(curriculum.stages))]
    return [
        load_scene(stage_dir(Path(scenes_dir), curriculum, i) / SCENE_FILE, curriculum, i)
        for i in range(len(curriculum.stages))
    ]


class StageEnv(gymnasium.Env):
    """Goal env of one curriculum; all stages compiled up front, `set_stage(i)` switches in place.

    curriculum: path of a curriculum YAML file, or a `Curriculum`.
    stage: index of the active stage. scenes_dir: load the stages from an export root written by
    `coher-kit compile` (checked against the curriculum) instead of compiling them in memory.
    _models: compiled stage models to copy (vector.py compiles once for all its envs).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 25}

    def __init__(
        self,
        curriculum: str | os.PathLike | Curriculum,
        stage: int = 0,
        render_mode: str | None = None,
        width: int = DEFAULT_SIZE,
        height: int = DEFAULT_SIZE,
        scenes_dir: str | os.PathLike | None = None,
        _models: list[mujoco.MjModel] | None = None,
    ):
        if not isinstance(curriculum, Curriculum):
            from coher_kit.curriculum.loader import load_curriculum

            curriculum = load_curriculum(curriculum)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None; got {render_mode!r}")
        self.curriculum = curriculum
        self.robot = curriculum.robot
        self.world_from_table_m = world_from_table_m(curriculum.robot)
        self.task = curriculum.task
        self.has_object = curriculum.task != "reach"
        self.block_gripper = curriculum.task != "pick_and_place"
        self.distance_threshold = curriculum.distance_threshold_m
        self.max_episode_steps = curriculum.episode_steps
        self.render_mode = render_mode
        self.width, self.height = width, height
        stage = check_stage_index(curriculum, stage)  # a number or a name
        self._stages = curriculum.resolved_stages()
        if _models is None:
            _models = compile_models(curriculum, scenes_dir)
        self._sims = [self._build(i, copy.copy(m)) for i, m in enumerate(_models)]
        self._renderers: dict[int, object] = {}
        self._difficulty = 1.0
        self.set_stage(stage)
        self.goal = self._sim.initial_gripper_xpos.copy()

        obs_dim = 25 if self.has_object else 10
        self.action_space = spaces.Box(-1.0, 1.0, shape=(4,), dtype="float32")
        self.observation_space = spaces.Dict(
            dict(
                desired_goal=spaces.Box(-np.inf, np.inf, shape=(3,), dtype="float64"),
                achieved_goal=spaces.Box(-np.inf, np.inf, shape=(3,), dtype="float64"),
                observation=spaces.Box(-np.inf, np.inf, shape=(obs_dim,), dtype="float64"),
            )
        )
        self._low, self._high = self.action_space.low, self.action_space.high

    # ---------------------------------------------------------------- set-up
    def _build(self, index: int, model: mujoco.MjModel) -> _Sim:
        cur, stage = self.curriculum, self._stages[index]
        data = mujoco.MjData(model)
        boxes = Boxes.of_stage(stage, self.world_from_table_m)
        ctx = dict(index=index, stage=stage.name)
        sim = _Sim(model, data, None, None)  # samplers need the settled heights, set below
        self._cache_indices(sim)
        for ob in stage.obstacles:
            g = _id(model, mujoco.mjtObj.mjOBJ_GEOM, ob.name)
            b = int(model.geom_bodyid[g])
            sim.obstacles[ob.name] = (g, b, int(model.geom_contype[g]), int(model.geom_conaffinity[g]),
                                      model.geom_rgba[g].copy(), model.geom_size[g].copy(), model.body_pos[b].copy())

        # gymnasium-robotics _env_setup: joints, mocap welds, 10 x 20 substeps at the start target.
        for name, value in initial_joints(cur.robot, cur.task):
            data.qpos[model.jnt_qposadr[_id(model, mujoco.mjtObj.mjOBJ_JOINT, name)]] = value
        if self.has_object:
            half = cur.object.half_size_m
            spot = self._settle_spot(cur, boxes, half, ctx)
            data.qpos[sim.obj_qadr : sim.obj_qadr + 7] = (*spot, 1.0, 0.0, 0.0, 0.0)
        for i in range(model.neq):
            if int(model.eq_type[i]) == int(mujoco.mjtEq.mjEQ_WELD):
                model.eq_data[i, :7] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
        mujoco.mj_forward(model, data)
        data.mocap_pos[sim.mocap] = table_to_world(cur.gripper.start_m, cur.robot)
        data.mocap_quat[sim.mocap] = GRIPPER_QUAT
        # The arm moves to the start with the obstacles out of its way (a wall between Fetch's own
        # start and the curriculum's would catch the gripper and leave it elsewhere), then they are
        # back, and the start must be clear of them.
        ob_geoms = [v[0] for v in sim.obstacles.values()]
        model.geom_contype[ob_geoms] = model.geom_conaffinity[ob_geoms] = 0
        for _ in range(PANDA_SETTLE_STEPS if cur.robot == "panda" else SETTLE_STEPS):
            mujoco.mj_step(model, data, nstep=SUBSTEPS)
        for gid, _, contype, conaffinity, *_ in sim.obstacles.values():
            model.geom_contype[gid], model.geom_conaffinity[gid] = contype, conaffinity
        self._check_start_clear(sim, ctx)
        sim.initial_gripper_xpos = data.site_xpos[sim.grip_site].copy()
        sim.init_time = data.time
        sim.init_qpos = data.qpos.copy()
        sim.init_qvel = data.qvel.copy()

        if self.has_object:
            sim.height_offset = float(data.site_xpos[sim.obj_site][2])
        rest = sim.height_offset if self.has_object else None
        sim.object_sampler, sim.goal_sampler = stage_samplers(cur, boxes, ctx, rest)
        # A fully blocked region fails here, at construction, not at the first reset of that stage.
        probe = np.random.default_rng(0)
        for sampler in (sim.object_sampler, sim.goal_sampler):
            if sampler is not None:
                sampler.sample(probe)
        return sim

    def _check_start_clear(self, sim: _Sim, ctx: dict) -> None:
        """Raise ValueError where the robot at its start pose touches an obstacle."""
        if not sim.obstacles:
            return
        m, d = sim.model, copy.copy(sim.data)  # a copy: the set-up state stays as mj_step left it
        mujoco.mj_forward(m, d)
        names = {v[0]: k for k, v in sim.obstacles.items()}
        for c in d.contact[: d.ncon]:
            for ob, other in ((c.geom1, c.geom2), (c.geom2, c.geom1)):
                body = int(m.geom_bodyid[other])
                name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, body) or ""
                if ob in names and is_robot_name(name) and c.dist < -1e-4:
                    raise ValueError(ERR_START_BLOCKED.format(
                        ob=names[ob], body=name, start=list(self.curriculum.gripper.start_m), **ctx))

    def _settle_spot(self, cur: Curriculum, boxes: Boxes, half: float, ctx: dict) -> tuple[float, float, float]:
        # Fetch's own spot unless an obstacle is there; else a free spot of the object region.
        # Fetch drops the cube in at table height (z = table top), the set-up pushes it out.
        world = table_to_world(SETTLE_OBJECT_TABLE_M, cur.robot)
        resting = world + (0.0, 0.0, half)
        if boxes.overlaps(resting, half)[0]:
            region = dict(ctx, what="object", region=describe(cur.object.region, "object.region"))
            sampler = PointSampler(cur.object.region, float(resting[2]), half, boxes, region, origin=self.world_from_table_m)
            world = sampler.sample(np.random.default_rng(0)) - (0.0, 0.0, half)
        return tuple(float(v) for v in world)

    def _cache_indices(self, s: _Sim) -> None:
        m = s.model
        site, body, joint = mujoco.mjtObj.mjOBJ_SITE, mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_JOINT
        s.grip_site = _id(m, site, "robot0:grip")
        s.grip_body = _id(m, body, "robot0:gripper_link")
        s.mocap = int(m.body_mocapid[_id(m, body, "robot0:mocap")])
        s.target_site = _id(m, site, "target0")
        robot = [j for j in range(m.njnt) if (mujoco.mj_id2name(m, joint, j) or "").startswith("robot")]
        s.grip_state_qadr = _as_slice([m.jnt_qposadr[j] for j in robot[-2:]])
        s.grip_state_dadr = _as_slice([m.jnt_dofadr[j] for j in robot[-2:]])
        fingers = PANDA_FINGER_JOINTS if self.robot == "panda" else FINGER_JOINTS
        s.finger_qadr = _as_slice(sorted(m.jnt_qposadr[_id(m, joint, n)] for n in fingers))
        s.ctrl_qadr = np.array([m.jnt_qposadr[m.actuator_trnid[i, 0]] for i in range(m.nu)], dtype=int)
        s.ctrl_relative = np.array([int(m.actuator_biastype[i]) != 0 for i in range(m.nu)], dtype=bool)
        if self.has_object:
            s.obj_site = _id(m, site, "object0")
            s.obj_qadr = int(m.jnt_qposadr[_id(m, joint, "object0:joint")])
        # One (9, nv) Jacobian: grip translation, cube translation, cube rotation; the three
        # row blocks are C-contiguous views that mj_jacSite fills, one matrix product reads them.
        s.jac = np.zeros((9, m.nv))
        s.jacp, s.jacp_obj, s.jacr_obj = s.jac[0:3], s.jac[3:6], s.jac[6:9]
        s.dt = SUBSTEPS * m.opt.timestep
        # Views into MjData (its buffers never move): attribute access on MjData builds a new
        # array object each time, a cost the ~20 us per-step budget cannot carry a dozen times.
        d = s.data
        s.v_qvel = d.qvel
        s.v_grip_xpos = d.site_xpos[s.grip_site]
        s.v_grip_qpos, s.v_grip_qvel = d.qpos[s.grip_state_qadr], d.qvel[s.grip_state_dadr]
        s.v_fingers = d.qpos[s.finger_qadr]
        s.v_mocap_pos, s.v_mocap_quat = d.mocap_pos[s.mocap], d.mocap_quat[s.mocap]
        s.v_body_xpos, s.v_body_xquat = d.xpos[s.grip_body], d.xquat[s.grip_body]
        if self.has_object:
            s.v_obj_xpos, s.v_obj_xmat = d.site_xpos[s.obj_site], d.site_xmat[s.obj_site]

    # ---------------------------------------------------------------- stages
    @property
    def num_stages(self) -> int:
        return len(self._sims)

    @property
    def stage(self) -> int:
        return self._stage_index

    @property
    def model(self) -> mujoco.MjModel:
        return self._sim.model

    @property
    def data(self) -> mujoco.MjData:
        return self._sim.data

    @property
    def initial_gripper_xpos(self) -> np.ndarray:
        return self._sim.initial_gripper_xpos.copy()

    @property
    def dt(self) -> float:
        return self._sim.dt

    def set_stage(self, index: int | str) -> None:
        """Switch to stage `index` (a number or a name; already compiled and set up); call reset()
        before stepping."""
        index = check_stage_index(self.curriculum, index)
        self._stage_index = index
        self._sim = self._sims[index]
        self._needs_reset = True

    @property
    def difficulty(self) -> float:
        """The obstacles' scale s in [0, 1] (1: as the curriculum gives them)."""
        return self._difficulty

    def set_difficulty(self, s: float) -> None:
        """Every stage's obstacles at the fraction s in [0, 1] of their size (the growth rule of
        coher_kit.curriculum.scaling; at 0 they are gone), changed in the compiled models in place:
        the boxes shrink inside their full-size volumes, whose bounding data stay valid, and the
        cube and goal samplers reject positions inside the scaled boxes. Call reset() next."""
        if not 0.0 <= s <= 1.0:
            raise ValueError(f"difficulty must be in [0, 1], got {s}")
        if s == self._difficulty:
            return
        for i, sim in enumerate(self._sims):
            self._scale_obstacles(i, sim, s)
        self._difficulty = s
        self._needs_reset = True

    def _scale_obstacles(self, index: int, sim: _Sim, s: float) -> None:
        stage, m = self._stages[index], sim.model
        kept = []
        for ob in stage.obstacles:
            gid, bid, contype, conaffinity, rgba, size, pos = sim.obstacles[ob.name]
            g = grown(ob, s, cube_half_m(self.curriculum))
            if g is None:  # not there: no contacts, not drawn
                m.geom_contype[gid] = m.geom_conaffinity[gid] = 0
                m.geom_rgba[gid, 3] = 0.0
                continue
            m.geom_contype[gid], m.geom_conaffinity[gid], m.geom_rgba[gid] = contype, conaffinity, rgba
            # relative to the compiled values, so that s = 1 gives them back bit for bit
            m.geom_size[gid] = size * (np.asarray(g.size_m) / np.asarray(ob.size_m))
            m.body_pos[bid] = pos + (np.asarray(g.center_m) - np.asarray(ob.center_m))
            kept.append(g)
        boxes = Boxes.of_stage(stage.model_copy(update={"obstacles": tuple(kept)}), self.world_from_table_m)
        rest = sim.height_offset if self.has_object else None
        sim.object_sampler, sim.goal_sampler = stage_samplers(
            self.curriculum, boxes, dict(index=index, stage=stage.name), rest)

    def obstacle_boxes(self) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """The current stage's obstacles as they are now (scaled by the difficulty; those at size 0
        left out): (centre, half extents, rotation matrix whose columns are the box axes) each, in
        the observation frame, metres."""
        s, out = self._sim, []
        for gid, *_ in s.obstacles.values():
            if s.model.geom_contype[gid] == 0 and s.model.geom_conaffinity[gid] == 0:
                continue
            bid = int(s.model.geom_bodyid[gid])
            body_r = np.empty(9)
            mujoco.mju_quat2Mat(body_r, s.model.body_quat[bid])
            geom_r = np.empty(9)
            mujoco.mju_quat2Mat(geom_r, s.model.geom_quat[gid])
            r = body_r.reshape(3, 3) @ geom_r.reshape(3, 3)
            # static boxes on the world body: their pose is the model's, valid before any mj_forward
            centre = s.model.body_pos[bid] + body_r.reshape(3, 3) @ s.model.geom_pos[gid]
            out.append((centre.copy(), s.model.geom_size[gid].copy(), r))
        return out

    def hand_extents(self, with_object: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """The hand's bounding box now, relative to the grip site (lo, hi; observation frame axes,
        metres): the collision geoms of the bodies from the fingers' common parent down, and with
        `with_object` the cube too (held in the hand)."""
        s = self._sim
        m, d = s.model, s.data
        if s.hand_geoms is None:
            fingers = [int(m.jnt_bodyid[j]) for j in range(m.njnt)
                       if s.finger_qadr.start <= m.jnt_qposadr[j] < s.finger_qadr.stop]

            def chain(b: int) -> list[int]:
                out = [b]
                while b:
                    b = int(m.body_parentid[b])
                    out.append(b)
                return out

            hand = next(b for b in chain(fingers[0]) if b in chain(fingers[-1]))
            s.hand_geoms = [g for g in range(m.ngeom) if hand in chain(int(m.geom_bodyid[g]))
                            and (m.geom_contype[g] or m.geom_conaffinity[g])]
        geoms = list(s.hand_geoms)
        if with_object:
            geoms += [g for g in range(m.ngeom) if m.geom_bodyid[g] == m.site_bodyid[s.obj_site]]
        signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
        pts = np.concatenate([d.geom_xpos[g] + (m.geom_aabb[g, :3] + signs * m.geom_aabb[g, 3:])
                              @ d.geom_xmat[g].reshape(3, 3).T for g in geoms])
        return pts.min(0) - s.v_grip_xpos, pts.max(0) - s.v_grip_xpos

    # ---------------------------------------------------------------- goal env API
    def compute_reward(self, achieved_goal, desired_goal, info=None):
        """Sparse reward -(|a - d| > threshold) as float32, vectorised over leading dimensions."""
        a, d = np.asarray(achieved_goal), np.asarray(desired_goal)
        if a.shape != d.shape:
            raise ValueError(f"achieved_goal shape {a.shape} differs from desired_goal shape {d.shape}")
        return -(np.linalg.norm(a - d, axis=-1) > self.distance_threshold).astype(np.float32)

    def compute_terminated(self, achieved_goal, desired_goal, info=None):
        return False

    def compute_truncated(self, achieved_goal, desired_goal, info=None):
        return False

    # ---------------------------------------------------------------- dynamics
    @property
    def goal(self) -> np.ndarray:
        """Desired goal (3,), Fetch world frame, metres."""
        return self._goal

    @goal.setter
    def goal(self, value) -> None:
        self._goal = np.array(value, dtype=float)
        self._goal_t = tuple(self._goal.tolist())

    def step(self, action):
        if self._needs_reset:
            raise RuntimeError(ERR_NEEDS_RESET)
        action = np.asarray(action)
        if action.shape != (4,):
            raise ValueError(f"action must have shape (4,); got {action.shape}")
        a = action.clip(-1.0, 1.0)  # same values and dtype as Fetch's clip to the float32 box
        s = self._sim
        m, d = s.model, s.data
        if m.nu:  # Fetch's ctrl_set_action: position actuators get qpos + command
            g = 0.0 if self.block_gripper else a[3]
            d.ctrl[:] = np.where(s.ctrl_relative, d.qpos[s.ctrl_qadr], 0.0) + g
        # Fetch's mocap_set_action: the mocap jumps to the gripper body, then moves by the delta.
        np.add(s.v_body_xpos, a[:3] * ACTION_SCALE_M, out=s.v_mocap_pos)
        np.add(s.v_body_xquat, GRIPPER_QUAT, out=s.v_mocap_quat)
        mujoco.mj_step(m, d, nstep=SUBSTEPS)
        if self.block_gripper:
            s.v_fingers.fill(0.0)
            # Fetch calls mj_forward here; the observation needs only positions and Jacobians,
            # and mj_step recomputes everything else from qpos/qvel, so kinematics suffice.
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
        obs = self._get_obs()
        self._elapsed += 1
        # One distance for both (compute_reward's formula). The reward is a Python float, as
        # gymnasium's Env.step documents and Stable-Baselines3's check_env requires; is_success
        # keeps Fetch's float32.
        dist = math.dist(self._achieved_t, self._goal_t)
        info = {"is_success": np.float32(dist < self.distance_threshold)}
        reward = -1.0 if dist > self.distance_threshold else 0.0
        return obs, reward, False, self._elapsed >= self.max_episode_steps, info

    def _get_obs(self):
        s = self._sim
        m, d, dt = s.model, s.data, s.dt
        mujoco.mj_jacSite(m, d, s.jacp, None, s.grip_site)
        if not self.has_object:
            obs = np.concatenate([s.v_grip_xpos, s.v_grip_qpos, (s.jacp @ s.v_qvel) * dt, s.v_grip_qvel * dt])
            self._achieved_t = tuple(obs[0:3].tolist())
            return {"observation": obs, "achieved_goal": obs[0:3].copy(), "desired_goal": self._goal.copy()}
        mujoco.mj_jacSite(m, d, s.jacp_obj, s.jacr_obj, s.obj_site)
        # Built from Python floats: two dozen tiny numpy operations would cost more than the
        # arithmetic; IEEE float64 either way, so the values are the same as Fetch's.
        vel = ((s.jac @ s.v_qvel) * dt).tolist()  # grip velp, cube velp, cube velr (times dt)
        gx, gy, gz = s.v_grip_xpos.tolist()
        ox, oy, oz = self._achieved_t = tuple(s.v_obj_xpos.tolist())
        fv0, fv1 = s.v_grip_qvel.tolist()
        obs = np.array(
            [gx, gy, gz, ox, oy, oz, ox - gx, oy - gy, oz - gz,
             *s.v_grip_qpos.tolist(),
             *mat2euler(s.v_obj_xmat.tolist()),
             vel[3] - vel[0], vel[4] - vel[1], vel[5] - vel[2],  # cube velocity relative to the grip
             vel[6], vel[7], vel[8], vel[0], vel[1], vel[2], fv0 * dt, fv1 * dt]
        )  # fmt: skip
        return {"observation": obs, "achieved_goal": obs[3:6].copy(), "desired_goal": self._goal.copy()}

    def _parse_options(self, options):
        if options is None:
            return None, None, False
        if not isinstance(options, Mapping) or set(options) - set(OPTION_KEYS):
            got = sorted(map(str, options)) if isinstance(options, Mapping) else type(options).__name__
            raise ValueError(ERR_OPTIONS.format(keys=", ".join(OPTION_KEYS), got=got))
        grasped = options.get("grasped", False)
        if not isinstance(grasped, (bool, np.bool_)):
            raise ValueError(f"reset option 'grasped' must be true or false; got {grasped!r}")
        if grasped and self.block_gripper:
            raise ValueError(ERR_GRASPED.format(task=self.task, got=True))
        parsed = []
        for key, sizes in (("object_pos", (2, 3)), ("goal", (3,))):
            value = options.get(key)
            if value is None:
                parsed.append(None)
                continue
            if key == "object_pos" and not self.has_object:
                raise ValueError(ERR_REACH_OBJECT)
            try:
                arr = np.array(value, dtype=float)
            except (TypeError, ValueError):
                arr = None
            if arr is None or arr.ndim != 1 or arr.shape[0] not in sizes or not np.all(np.isfinite(arr)):
                want = " or ".join(map(str, sizes))
                raise ValueError(ERR_OPTION_VALUE.format(key=key, want=want, got=value))
            parsed.append(arr)
        return (*parsed, bool(grasped))

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        forced_obj, forced_goal, grasped = self._parse_options(options)
        s = self._sim
        m, d = s.model, s.data
        stage = self._stages[self._stage_index]
        ctx = dict(index=self._stage_index, stage=stage.name)
        # gymnasium-robotics _reset_sim: clear buffers, restore the post-set-up state.
        mujoco.mj_resetData(m, d)
        d.time = s.init_time
        d.qpos[:] = s.init_qpos
        d.qvel[:] = s.init_qvel
        if self.has_object:
            if forced_obj is None:
                xy = s.object_sampler.sample(self.np_random)[:2]
            else:
                xy = forced_obj[:2]
                z = forced_obj[2] if forced_obj.shape[0] == 3 else s.init_qpos[s.obj_qadr + 2]
                if s.object_sampler.blocked((*xy, z)):
                    raise ValueError(ERR_FORCED_BLOCKED.format(key="object_pos", pos=forced_obj.tolist(), **ctx))
                if forced_obj.shape[0] == 3:
                    d.qpos[s.obj_qadr + 2] = z
            d.qpos[s.obj_qadr : s.obj_qadr + 2] = xy
        mujoco.mj_forward(m, d)
        if forced_goal is None:
            self.goal = s.goal_sampler.sample(self.np_random)
        else:
            if s.goal_sampler.blocked(forced_goal):
                raise ValueError(ERR_FORCED_BLOCKED.format(key="goal", pos=forced_goal.tolist(), **ctx))
            self.goal = forced_goal.copy()
        self._elapsed = 0
        self._needs_reset = False
        if grasped:
            self._grasp_cube()
        return self._get_obs(), {}

    def _grasp_cube(self) -> None:
        """Start the episode with the cube between the closed fingers (reset option `grasped`): a
        scripted grasp played with this env's own actions before the episode's first step (above
        the cube with the fingers open, down to it, close), not counted in the episode's steps. An
        exploration aid for training: a policy that never closed on the cube sees what lifting
        does. Test episodes do not use it."""
        s, closing = self._sim, 0
        for _ in range(GRASP_MAX_STEPS):
            grip, cube = s.v_grip_xpos.copy(), s.v_obj_xpos.copy()
            rel = cube - grip
            if closing == 0 and math.hypot(rel[0], rel[1]) > 0.01:
                target, g = cube + (0.0, 0.0, 0.05), 1.0
            elif closing == 0 and abs(rel[2]) > 0.008:
                target, g = cube, 1.0
            else:
                closing += 1
                target, g = grip, -1.0
                if closing > 5:
                    break
            self.step(np.array([*np.clip((target - grip) * 10.0, -1.0, 1.0), g]))
        self._elapsed = 0

    # ---------------------------------------------------------------- rendering
    def render(self):
        if self.render_mode is None:
            gymnasium.logger.warn("render() called without render_mode; pass render_mode='rgb_array'")
            return None
        s = self._sim
        m, d = s.model, s.data
        # Fetch's _render_callback: show the goal with the target0 site (body offset removed).
        offset = d.site_xpos[s.target_site] - m.site_pos[s.target_site]
        m.site_pos[s.target_site] = self.goal - offset
        mujoco.mj_forward(m, d)
        renderer = self._renderers.get(self._stage_index)
        if renderer is None:
            from gymnasium.envs.mujoco.mujoco_rendering import MujocoRenderer

            m.vis.global_.offwidth, m.vis.global_.offheight = self.width, self.height
            camera = dict(DEFAULT_CAMERA_CONFIG, lookat=table_to_world(CAMERA_LOOKAT_TABLE_M, self.robot))
            renderer = MujocoRenderer(m, d, camera, width=self.width, height=self.height)
            self._renderers[self._stage_index] = renderer
        return renderer.render(self.render_mode)

    def close(self):
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()


register()  # gymnasium.make(ENV_ID) works once this module is imported
