"""Sim-to-real rehearsal: a trained policy driven through the sim-to-real adapter against a MuJoCo
cell built from a layout.json, with what a real cell adds, one perturbation at a time and all
together (`coher-kit rehearse`).

The chain is the real one: the policy's action goes through `CommandAdapter` (absolute base-frame
targets, workspace clamp, gripper hysteresis) and `EnvBackend` executes the command in the as-built
scene that `import-franka` would write for the layout. The perturbations (all optional):

* **obstacles**: each obstacle of the real cell stands off its measured place by a measurement
  error, N(0, obstacle_error_m) along the table's x and y (height and yaw as measured); the policy
  does not observe obstacles, so this only changes what it collides with. Each episode plays in one
  of `cells` such cells, drawn once per rehearsal.
* **camera**: the cube's position reaches the policy from a camera at `camera_hz`, not from the
  simulator: each frame is the position at the frame's time (interpolated between control steps)
  plus N(0, camera_noise_m) per axis, and a frame is lost with probability `drop_rate` (the last
  one received is used). Once the fingers have closed on the cube (the latch clamped while the
  estimate was within `GRASPED_M` of the gripper), the cube's position comes from the gripper with
  the offset seen at that moment, as the paper did, until the latch releases (`held_cube:
  gripper`; the offset is taken between the cube and the gripper both at the frame's time). A cell
  whose camera still sees the cube in the hand can re-measure that offset from every frame it gets
  (`held_cube: refit`): the estimate then follows a cube that slips in the fingers or was never
  caught, instead of keeping the offset seen at the grasp; `held_smoothing_s` averages the offset
  over frames (an exponential average with that time constant) so that the camera's noise does not
  reach it whole. The cube's relative
  position and velocity in the observation follow the estimate; its orientation stays the
  simulator's.
* **latency**: the policy's action for the observation of step t is executed at step t + k
  (k = latency_steps; the robot holds still for the first k steps). The adapter turns it into a
  command when it is sent, from the gripper position measured then: a real loop reads the
  robot's own pose (1 kHz) as it sends, so only the observation (camera, inference) is late, and
  the displacement the policy asked for starts where the gripper is, as the paper's relative
  motions did. Built from the stale position instead, an absolute target drags the gripper back
  by the motion made meanwhile. The loop also predicts (`predict_latency`, on unless asked
  otherwise): the policy sees the observation `predict_ahead` makes for the step its command will
  run at, the gripper (and a held cube) moved on at its present velocity.

Every condition plays the same tasks (the same reset seeds), so the success rates are paired.
Success is the simulator's: the true cube within the distance threshold at the last step.
"""

from __future__ import annotations

import collections
import copy
import dataclasses
from typing import Callable

import numpy as np

from coher_kit.franka.adapter import Command, CommandAdapter, predict_ahead
from coher_kit.franka.backends import EnvBackend
from coher_kit.franka.layout import LayoutDoc

GRASPED_M = 0.03  # the cube estimate this close to the gripper when the latch clamps: held
CONDITIONS = ("nominal", "obstacles", "camera", "latency", "all")
TARGET_RATIO = 0.9  # with every perturbation, at least this share of the nominal success
HELD_CUBE = ("gripper", "refit")  # how the cell estimates a grasped cube (Perturbations.held_cube)


class RehearsalError(ValueError):
    """Bad rehearsal settings or a layout that builds no cell."""


@dataclasses.dataclass(frozen=True)
class Perturbations:
    """What a real cell adds (defaults: a careful tape-measure, a 30 Hz camera, one step of latency)."""

    obstacle_error_m: float = 0.01
    camera_noise_m: float = 0.003
    camera_hz: float = 30.0
    drop_rate: float = 0.1
    latency_steps: int = 1
    cells: int = 5
    held_cube: str = "gripper"  # a grasped cube: 'gripper' (the offset seen at the grasp) or 'refit'
    held_smoothing_s: float = 0.0  # refit: time constant of the offset's exponential average (0: each frame's)

    def __post_init__(self):
        for name in ("obstacle_error_m", "camera_noise_m", "held_smoothing_s"):
            if not getattr(self, name) >= 0:
                raise RehearsalError(f"{name} must be at least 0, got {getattr(self, name)}")
        if not self.camera_hz > 0:
            raise RehearsalError(f"camera_hz must be above 0, got {self.camera_hz}")
        if not 0 <= self.drop_rate < 1:
            raise RehearsalError(f"drop_rate must be in [0, 1), got {self.drop_rate}")
        if self.held_cube not in HELD_CUBE:
            raise RehearsalError(f"held_cube must be one of {', '.join(HELD_CUBE)}, got '{self.held_cube}'")
        if self.latency_steps < 0 or self.cells < 1:
            raise RehearsalError(f"latency_steps must be at least 0 and cells at least 1, got {self.latency_steps}, "
                                 f"{self.cells}")

    def only(self, condition: str) -> Perturbations:
        """These settings with every perturbation but `condition`'s off ('all': all on, 'nominal': none)."""
        if condition not in CONDITIONS:
            raise RehearsalError(f"unknown condition '{condition}' (one of {', '.join(CONDITIONS)})")
        keep = {"obstacles": {"obstacle_error_m"}, "camera": {"camera_noise_m", "drop_rate", "camera_hz"},
                "latency": {"latency_steps"}, "nominal": set(), "all": None}[condition]
        if keep is None:
            return self
        off = {"obstacle_error_m": 0.0, "camera_noise_m": 0.0, "drop_rate": 0.0, "latency_steps": 0}
        return dataclasses.replace(self, **{k: v for k, v in off.items() if k not in keep},
                                   **({} if "camera_hz" in keep else {"camera_hz": float("inf")}))

    @property
    def camera(self) -> bool:
        return np.isfinite(self.camera_hz)


class CubeCamera:
    """The cube's position as a camera and the gripper report it (see the module's docstring)."""

    def __init__(self, p: Perturbations, dt_s: float, rng: np.random.Generator):
        self.p, self.dt, self.rng = p, dt_s, rng
        self.reset()

    def reset(self):
        self.last_frame: np.ndarray | None = None
        self.prev_true: np.ndarray | None = None
        self.prev_grip: np.ndarray | None = None
        self.frame_grip: np.ndarray | None = None  # the gripper at the newest frame's time
        self.offset: np.ndarray | None = None  # cube - gripper while held
        self.t = 0

    def estimate(self, true_cube: np.ndarray, grip: np.ndarray, clamped: bool) -> np.ndarray:
        """The estimate at this control step, given the true cube, the gripper and the latch."""
        if not self.p.camera:
            self.t += 1
            return true_cube.copy()
        frame = self._frame(true_cube, grip)
        if not clamped:
            self.offset = None
        elif frame is not None and (np.linalg.norm(frame - self.frame_grip) < GRASPED_M if self.offset is None
                                    else self.p.held_cube == "refit"):
            seen = frame - self.frame_grip  # both at the frame's time: a carried cube has no lag
            if self.offset is None or self.p.held_smoothing_s <= 0:
                self.offset = seen
            else:  # averaged over frames: a rigid grasp's offset is constant, the camera's noise is not
                frame_s = max(self.dt, 1.0 / self.p.camera_hz)
                self.offset = self.offset + (1.0 - np.exp(-frame_s / self.p.held_smoothing_s)) * (seen - self.offset)
        if self.offset is not None:
            return grip + self.offset
        return self.last_frame.copy()

    def _frame(self, true_cube: np.ndarray, grip: np.ndarray) -> np.ndarray | None:
        """The newest frame taken since the last control step (None when none came); the gripper's
        position at the frame's time goes to `frame_grip`."""
        now = self.t * self.dt
        self.t += 1
        prev = self.prev_true if self.prev_true is not None else true_cube
        prev_grip = self.prev_grip if self.prev_grip is not None else grip
        self.prev_true, self.prev_grip = true_cube.copy(), grip.copy()
        frame_t = np.floor(now * self.p.camera_hz + 1e-9) / self.p.camera_hz  # the latest frame's time
        if self.last_frame is not None and now - frame_t >= self.dt - 1e-12:
            return None  # no frame since the last step (camera slower than control)
        w = 1.0 - (now - frame_t) / self.dt if self.dt > 0 else 1.0  # interpolate back to the frame's time
        seen = prev + w * (true_cube - prev)
        measured = seen + self.rng.normal(0.0, self.p.camera_noise_m, 3)
        if self.last_frame is not None and self.rng.random() < self.p.drop_rate:
            return None  # lost: the last frame received stands
        self.last_frame, self.frame_grip = measured, prev_grip + w * (grip - prev_grip)
        return measured


def cell_curricula(doc: LayoutDoc, error_m: float, cells: int, rng: np.random.Generator):
    """The cell as measured (the one-stage curriculum import-franka makes of `doc`) and `cells` real
    cells whose obstacles stand off by N(0, error_m) along the table's x and y; returns the nominal
    curriculum, the real ones, and each real cell's shifts {obstacle: (dx, dy)} in metres. A shifted
    wall may hang past the table edge, as a real one would."""
    from coher_kit.curriculum.models import Curriculum
    from coher_kit.franka.importer import LayoutImportError, import_layout

    try:
        nominal, data, _ = import_layout(doc)
    except LayoutImportError as e:
        raise RehearsalError(f"the layout builds no cell: {e}") from None
    real, shifts = [], []
    for _ in range(cells):
        d = copy.deepcopy(data)
        moved = {}
        for ob in d["stages"][0]["obstacles"]:
            dx, dy = rng.normal(0.0, error_m, 2)
            ob["pos_m"] = [ob["pos_m"][0] + dx, ob["pos_m"][1] + dy, *ob["pos_m"][2:]]
            moved[ob["name"]] = (float(dx), float(dy))
        real.append(Curriculum.model_validate(d))
        shifts.append(moved)
    return nominal, real, shifts


def _observed(obs: dict, cube: np.ndarray, prev_cube: np.ndarray | None, prev_grip: np.ndarray | None = None) -> dict:
    """The observation with the cube's position (and what follows from it) replaced by an estimate.
    The cube's velocity relative to the grip becomes the two displacements of the last step, both
    differenced (`prev_grip`): a camera gives no instantaneous velocity, and a displacement less an
    instantaneous velocity (smaller while the mocap eases off) would show a held cube sliding."""
    o = obs["observation"].copy()
    grip = o[0:3]
    if prev_cube is not None:
        grip_step = o[20:23] if prev_grip is None else grip - prev_grip
        o[14:17] = (cube - prev_cube) - grip_step  # cube displacement per step relative to the grip's
    o[3:6], o[6:9] = cube, cube - grip
    return {"observation": o, "achieved_goal": cube.copy(), "desired_goal": obs["desired_goal"].copy()}


def play_episode(policy, backend: EnvBackend, adapter: CommandAdapter, p: Perturbations, seed: int,
                 rng: np.random.Generator, predict_latency: bool = True) -> float:
    """One episode through the adapter with perturbations p; returns the simulator's success. With
    latency and `predict_latency`, the policy sees the observation `predict_ahead` makes for the
    step at which its command will run (the cube held when the fingers were told to clamp and
    its estimate is within GRASPED_M of the gripper)."""
    backend.reset(seed=seed)
    if hasattr(policy, "reset"):  # a stateful controller (scripted, recurrent) starts afresh
        policy.reset()
    camera = CubeCamera(p, backend.env.dt, rng)
    pending: collections.deque[np.ndarray] = collections.deque()  # actions on their way to the robot
    prev_cube, prev_grip, start_gripper = None, None, adapter.latch.state
    executed = start_gripper  # what the fingers were last told
    while not (backend.terminated or backend.truncated):
        true = backend.obs["observation"]
        cube = camera.estimate(true[3:6].copy(), true[0:3].copy(), executed == "clamp")
        obs = _observed(backend.obs, cube, prev_cube, prev_grip) if p.camera else backend.obs
        prev_cube, prev_grip = cube, true[0:3].copy()
        if predict_latency and p.latency_steps > 0:
            held = executed == "clamp" and float(np.linalg.norm(cube - true[0:3])) < GRASPED_M
            obs = predict_ahead(obs, p.latency_steps, held)
        pending.append(policy.act(obs))
        if len(pending) > p.latency_steps:
            # the command is made as it is sent, from the gripper position measured then
            sent = adapter.command(pending.popleft(), backend.gripper_position_m())
            backend.apply(sent)
            executed = sent.gripper
        else:  # the first commands are still on their way: hold where the gripper is
            here = backend.gripper_position_m()
            backend.apply(Command(here, here, False, start_gripper, False))
    return float(backend.info.get("is_success", 0.0))


def rehearse(policy, doc: LayoutDoc, episodes: int = 50, seed: int = 0, perturbations: Perturbations | None = None,
             conditions: tuple[str, ...] = CONDITIONS, progress: Callable[[int, int], None] | None = None,
             predict_latency: bool = True) -> dict:
    """Success of `policy` (anything with .act(obs)) in the cell of `doc` under each condition."""
    from coher_kit.sim.env import StageEnv

    if episodes < 1:
        raise RehearsalError(f"episodes must be at least 1, got {episodes}")
    p = perturbations or Perturbations()
    nominal, real, _ = cell_curricula(doc, p.obstacle_error_m, p.cells, np.random.default_rng(seed))
    envs: dict[int, StageEnv] = {}

    def env_for(cell: int | None) -> StageEnv:
        key = -1 if cell is None else cell
        if key not in envs:
            envs[key] = StageEnv(nominal if cell is None else real[cell], stage=0)
        return envs[key]

    out = {"episodes": episodes, "seed": seed, "perturbations": dataclasses.asdict(p),
           "latency_prediction": predict_latency, "conditions": {}}
    total, done = episodes * len(conditions), 0
    try:
        for name in conditions:
            q = p.only(name)
            crng = np.random.default_rng([seed, CONDITIONS.index(name)])
            wins = []
            for k in range(episodes):
                env = env_for(k % p.cells if q.obstacle_error_m > 0 else None)
                adapter = CommandAdapter.from_layout(doc)
                wins.append(play_episode(policy, EnvBackend(env, adapter), adapter, q, seed + k, crng, predict_latency))
                done += 1
                if progress is not None:
                    progress(done, total)
            out["conditions"][name] = {"success": float(np.mean(wins)), "successes": int(np.sum(wins))}
    finally:
        for e in envs.values():
            e.close()
    nominal = out["conditions"].get("nominal", {}).get("success")
    if nominal is not None and "all" in out["conditions"]:
        out["ratio_all_to_nominal"] = out["conditions"]["all"]["success"] / nominal if nominal > 0 else None
        out["target_ratio"] = TARGET_RATIO
    return out


def rehearse_run(run, layout_path, episodes: int = 50, which: str = "final", seed: int = 0,
                 perturbations: Perturbations | None = None,
                 progress: Callable[[int, int], None] | None = None, predict_latency: bool = True) -> dict:
    """`rehearse` for a run directory's saved policy and a layout.json file (exported, or measured
    and edited). Raises RehearsalError, PolicyError or LayoutImportError with one readable line."""
    from pathlib import Path

    from coher_kit.curriculum.loader import load_curriculum
    from coher_kit.franka.export import load_layout_file
    from coher_kit.train.policy import PolicyError, load_policy

    run = Path(run)
    if not (run / "curriculum.yaml").exists():
        raise PolicyError(f"{run}: no curriculum.yaml (is this a coher-kit run directory?)")
    doc = load_layout_file(layout_path)
    trained = load_curriculum(run / "curriculum.yaml")
    s = doc.settings
    if s.task == "reach":
        raise RehearsalError(f"{layout_path}: a reach cell has no cube to rehearse with")
    if (s.task, s.robot) != (trained.task, trained.robot):
        raise RehearsalError(f"{layout_path}: the layout is a {s.task} cell for robot '{s.robot}'; the run trained "
                             f"{trained.task} on '{trained.robot}' (export the layout from the run's curriculum)")
    policy = load_policy(run, which)
    out = rehearse(policy, doc, episodes, seed, perturbations, progress=progress, predict_latency=predict_latency)
    source = policy.source.relative_to(run) if policy.source.is_relative_to(run) else policy.source
    return {"run": str(run), "policy": source.as_posix(), "layout": str(layout_path),
            "stage_name": doc.source.stage_name, **out}


def summary_lines(out: dict) -> list[str]:
    """A person's lines beside the JSON: each condition's success, and the verdict against the target."""
    n = out["episodes"]
    lines = [f"{out['run']}: {out['policy']} in the cell of {out['layout']} ('{out['stage_name']}'), {n} tasks each:"]
    for name, c in out["conditions"].items():
        lines.append(f"  {name:<9} {c['successes']:>4}/{n} ({c['success']:.0%})")
    ratio = out.get("ratio_all_to_nominal")
    if ratio is not None:
        verdict = "meets" if ratio >= out["target_ratio"] else "misses"
        lines.append(f"  all perturbations keep {ratio:.0%} of the nominal success: {verdict} the "
                     f"{out['target_ratio']:.0%} target")
    elif "all" in out["conditions"]:
        lines.append("  the nominal success is 0: nothing to keep (train further before rehearsing)")
    return lines
