"""Library functions behind `coher-kit train` and `coher-kit evaluate`."""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np
import yaml

from coher_kit.train.config import METHODS, ConfigError, TrainConfig, build_config, load_overrides
from coher_kit.train.policy import PolicyError, load_policy
from coher_kit.train.rundir import RunDir, RunDirError, RunIdentity, effective_config, library_versions, machine_info, task_sha256

# Settings that may change when a run is resumed: the budget and the machinery, not the task or the
# learner. num_envs, test_envs and device do change the numbers from there on (the order of episodes
# and updates, the test tasks, the floating point), so every resume appends a `resumed` event to
# events.jsonl with the keys it changed and the versions it ran with.
RESUMABLE_OVERRIDES = ("max_episodes", "device", "num_envs", "torch_threads", "parallel_grads", "test_envs", "collector",
                       "keep_checkpoints", "keep_shift_checkpoints")


# A run whose config.yaml predates these keys resumes with the behaviour it was started with.
LEGACY_DEFAULTS = {"test_seeding": "stream", "eval_early_stop": False}


def default_run_dir(task_name: str, method: str, seed: int) -> Path:
    return Path("runs") / f"{task_name}-{method}-s{seed}"


def _stored_config(root: Path) -> dict:
    try:
        return yaml.safe_load((root / "config.yaml").read_text()) or {}
    except (OSError, yaml.YAMLError) as e:
        raise RunDirError(f"{root / 'config.yaml'}: cannot read the run's config ({e})") from None


def compose_config(recipe: str | None = None, runtime: str | None = None, overrides: dict | None = None,
                   source: str = "command line", runs: int = 1, task: str | None = None,
                   robot: str | None = None, **cli: object) -> tuple[TrainConfig, str, str, str]:
    """A new run's config: defaults < recipe (None = DEFAULT_RECIPE; its values for the curriculum's
    `task` over its own, those for the task on the curriculum's `robot` over the task's) < runtime
    profile (None = chosen from the cores for one of `runs` runs side by side) < the --config
    file's `overrides` < the command-line values (None = not given).
    Returns (config, recipe name, profile name, how the profile was chosen). Raises ConfigError."""
    from coher_kit.train.recipes import DEFAULT_RECIPE, load_recipe
    from coher_kit.train.runtime import PROFILES, resolve_profile

    name = recipe or DEFAULT_RECIPE
    try:
        profile, chosen = resolve_profile(runtime, runs)
    except ValueError as e:
        raise ConfigError(str(e)) from None
    values = {**load_recipe(name).values_for(task, robot), **PROFILES[profile].values, **(overrides or {})}
    return build_config(values, source, **cli), name, profile, chosen


def _resume_config(root: Path, recipe: str | None, runtime: str | None, overrides: dict, cli: dict,
                   src: str) -> tuple[TrainConfig, dict]:
    """A resumed run's config: the one recorded in its run directory, with the RESUMABLE_OVERRIDES
    asked for (--config, an explicit --runtime, the command line). A --recipe other than the
    recorded one, or another non-resumable value, is refused. Returns (config, stored config)."""
    from coher_kit.train.runtime import PROFILES, resolve_profile

    recorded = RunDir.recipe_of(root)
    if recipe is not None and recipe != recorded:
        if recorded is None:
            raise ConfigError(f"--recipe {recipe}: the run in {root} records no recipe (it was started before "
                              "recipes); resume it without --recipe")
        raise ConfigError(f"--recipe {recipe}: the run in {root} was started with recipe {recorded}; resume it "
                          f"with --recipe {recorded} or without --recipe")
    profile = {}
    if runtime is not None:  # only an explicit profile: a resume never takes a new automatic one
        try:
            profile = PROFILES[resolve_profile(runtime)[0]].values
        except ValueError as e:
            raise ConfigError(str(e)) from None
        # the kernels a run chose when it started stay (a probe now might choose otherwise)
        profile = {k: v for k, v in profile.items() if not (k == "cpu_linear" and v == "auto")}
    stored = _stored_config(root) if (root / "config.yaml").exists() else {}
    requested = {**profile, **overrides, **{k: v for k, v in cli.items() if v is not None}}
    wanted = build_config(requested, src).model_dump(mode="json")  # checks keys and values
    defaults = TrainConfig().model_dump(mode="json")
    for k in requested:
        # a key the run's config.yaml lacks (written before the key existed) resumes at its default
        before = stored[k] if k in stored else LEGACY_DEFAULTS.get(k, defaults[k])
        if stored and k not in RESUMABLE_OVERRIDES and before != wanted[k]:
            was = repr(before) if k in stored else f"{before!r}, the default: its config.yaml predates '{k}'"
            raise ConfigError(f"{src}: '{k}' differs from the run being resumed ({was}); "
                              f"only {', '.join(RESUMABLE_OVERRIDES)} may change on --resume")
    # keys added later whose defaults would change a run written without them
    legacy = {k: v for k, v in LEGACY_DEFAULTS.items() if stored and k not in stored}
    values = {**legacy, **stored, **{k: v for k, v in requested.items() if k in RESUMABLE_OVERRIDES}}
    return build_config(values, str(root / "config.yaml")), stored


def _resolve_kernels(cfg: TrainConfig) -> tuple[TrainConfig, dict | None]:
    """`cpu_linear: auto` of a new run on a CPU: the faster kernels of this machine's probe, written
    into the config (config.yaml keeps the choice, so a resume computes with the same kernels)."""
    if cfg.cpu_linear != "auto":
        return cfg, None
    from coher_kit.train.runtime.kernels import cfg_threads, probe_cpu_linear
    from coher_kit.train.trainer import resolve_device

    if resolve_device(cfg.device).type != "cpu" or cfg.precision != "fp32":
        return cfg.model_copy(update={"cpu_linear": "blas"}), None  # ignored there: say what runs
    probe = probe_cpu_linear(cfg_threads(cfg))
    return cfg.model_copy(update={"cpu_linear": probe["choice"]}), probe


def prepare_training(file: Path, method: str | None = None, seed: int | None = None, run_dir: Path | None = None,
                     device: str | None = None, max_episodes: int | None = None, config: Path | None = None,
                     resume: bool = False, reporter: Callable[[dict], None] | None = None,
                     recipe: str | None = None, runtime: str | None = None, sets: dict | None = None,
                     difficulty: str | None = None):
    """Check everything and build the Trainer (not started). recipe: a shipped recipe's name (None:
    DEFAULT_RECIPE for a new run, the recorded one on resume); runtime: a runtime profile's name
    (None or 'auto': chosen from the cores; on resume None keeps the recorded settings); sets:
    config values given on the command line (`--set`), over the --config file. Raises
    ConfigError, RunDirError, CurriculumError with a one-line message."""
    from coher_kit.train.envs import curriculum_task
    from coher_kit.train.runtime import runtime_record
    from coher_kit.train.trainer import Trainer

    if method is not None and method not in METHODS:
        raise ConfigError(f"--method: unknown method '{method}' (choose {', '.join(METHODS[:-1])} or {METHODS[-1]})")
    task = curriculum_task(file)  # a file that is not a curriculum (binary, bad YAML) fails here, one line
    text = Path(file).read_text()
    overrides = load_overrides(config) if config is not None else {}
    named = {"method": method, "seed": seed, "device": device, "max_episodes": max_episodes, "difficulty": difficulty}
    cli = {**(sets or {}), **{k: v for k, v in named.items() if v is not None}}
    src = str(config) if config is not None else "command line"
    if resume:
        root = run_dir or default_run_dir(task.name, cli.get("method", "coher"), cli.get("seed", 0))
        cfg, stored = _resume_config(root, recipe, runtime, overrides, cli, src)
    else:
        cfg, recipe, profile, chosen = compose_config(recipe, runtime, overrides, src, task=task.kind, robot=task.robot, **cli)
        cfg, probe = _resolve_kernels(cfg)
        root = run_dir or default_run_dir(task.name, cfg.method, cfg.seed)
    identity = RunIdentity(task.name, task_sha256(text), cfg.method, cfg.seed)
    RunDir.check(root, identity, resume)  # at once, not after the demonstrations are recorded
    trainer = Trainer(task, cfg, None, reporter)  # fails (device, env) before anything is written
    try:
        rd = trainer.run_dir = RunDir.open(root, identity, resume=resume, meta=None if resume else {"recipe": recipe})
        if resume:
            trainer.resume()  # drops the events after its checkpoint (and earlier sessions that saved nothing)
            effective = effective_config(stored, rd.read_events()) if stored else {}
            dumped = cfg.model_dump(mode="json")
            changed = {k: [effective.get(k), dumped[k]] for k in RESUMABLE_OVERRIDES if effective.get(k) != dumped[k]}
            rd.append_event({"event": "resumed", "episodes": trainer.state.episodes, "changed": changed,
                             "versions": library_versions(), "machine": machine_info(trainer.agent.device)})
        else:
            stages = [{"index": i, "name": n, "delta": d} for i, (n, d) in enumerate(zip(task.stage_names, task.stage_deltas))]
            resolved = curriculum_resolved(file)
            dumped = cfg.model_dump(mode="json")
            rd.write_setup(yaml.safe_dump(dumped, sort_keys=False), stages, text, resolved,
                           device=trainer.agent.device, runtime=runtime_record(profile, chosen, dumped, probe))
    except BaseException:
        trainer.close()
        raise
    return trainer


def curriculum_resolved(file: Path) -> dict:
    """The curriculum with every default filled in and each stage's complete obstacle list."""
    from coher_kit.curriculum.loader import load_curriculum

    cur = load_curriculum(file)
    return {**cur.model_dump(mode="json", exclude={"stages"}),
            "stages": [s.model_dump(mode="json") for s in cur.resolved_stages()]}


# --- evaluate -----------------------------------------------------------------------------------


def _stage_env_for(curriculum: Path, render: bool):
    """The run's curriculum env, rendering frames when a video is asked for."""
    from coher_kit.train.envs import make_stage_env

    return make_stage_env(str(curriculum), render_mode="rgb_array" if render else None)


def run_stage_env(root: Path, stage: int):
    """The env of a run's curriculum set to one stage, for the scripts that replay a run's
    policies there; raises CompileError (the env closed) for a stage the curriculum lacks."""
    from coher_kit.sim.compiler import CompileError

    env = _stage_env_for(Path(root) / "curriculum.yaml", render=False)
    try:
        env.set_stage(stage)
    except CompileError:
        env.close()
        raise
    return env


def frame_shift_m(trained_robot: str, played_robot: str) -> np.ndarray | None:
    """What to add to a position observed in the played robot's world frame to express it in the
    trained robot's (None when they are the same robot)."""
    from coher_kit.frames import world_from_table_m

    if trained_robot == played_robot:
        return None
    return np.subtract(world_from_table_m(trained_robot), world_from_table_m(played_robot))


def in_frame(obs: dict, shift: np.ndarray | None) -> dict:
    """The observation with its positions (gripper, cube, achieved and desired goal) moved by shift;
    the relative positions and velocities stay as they are."""
    if shift is None:
        return obs
    o = obs["observation"].copy()
    o[0:3] += shift
    if o.shape[0] >= 25:  # with a cube (Fetch's 25-value layout): its position too
        o[3:6] += shift
    return {"observation": o, "achieved_goal": obs["achieved_goal"] + shift, "desired_goal": obs["desired_goal"] + shift}


class StartError(ValueError):
    """evaluate_run's start, or its other curriculum, is not one the run allows; `option` names the
    command-line option it came from."""

    def __init__(self, message: str, option: str = "--start"):
        super().__init__(message)
        self.option = option


def _relative(path: Path, root: Path) -> str:
    """A file of a run directory as the run names it (policy_best.pt, checkpoints/ckpt_.../state.pt)."""
    try:
        return Path(path).resolve().relative_to(Path(root).resolve()).as_posix()
    except ValueError:
        return Path(path).name


AIR_GOAL_M = 0.01  # a goal this far above the cube's start is "in the air"
LIFTED_M = 0.05  # a cube that rose this much was lifted, not pushed


def evaluate_run(root: Path, stage: int | str | None = None, episodes: int = 100, video: Path | None = None,
                 which: str = "final", seed: int = 12345, video_episodes: int | None = None,
                 progress: Callable[[int, int], None] | None = None, start: str = "normal",
                 on: Path | None = None) -> dict:
    """Success rate of a run's saved policy on one stage (number or name; default the stage it
    was saved on): deterministic rollouts, success at the last step.

    Tasks with an object also get `goals`: success apart for goals on the table and goals in the
    air (the desired z more than 1 cm above the cube's start), and the share of episodes in which
    the cube rose more than 5 cm (a policy that pushes and never grasps scores 0 there).
    start: 'grasped' starts every episode with the cube between the closed fingers (pick-and-place).
    on: another curriculum file to play the policy on (say the Panda version of a Fetch curriculum);
    where its robot differs, the positions the policy observes are moved into the frame it was
    trained in (both frames are the table frame translated: coher_kit.frames).

    video: also write an mp4 of the first `video_episodes` rollouts (all when None).
    progress: called as progress(done, total) after each episode. Raises PolicyError,
    CurriculumError, or StageLookupError for a stage the curriculum does not have."""
    from coher_kit.curriculum.loader import load_curriculum

    root = Path(root)
    curriculum = root / "curriculum.yaml"
    if not curriculum.exists():
        raise PolicyError(f"{root}: no curriculum.yaml (is this a coher-kit run directory?)")
    policy = load_policy(root, which)
    trained = load_curriculum(curriculum)
    played = Path(on) if on is not None else curriculum
    cur = load_curriculum(played) if on is not None else trained
    if on is not None and (cur.task != trained.task):
        raise StartError(f"{on}: a {cur.task} curriculum; the run trained {trained.task}", "--on")
    stage = policy.stage if stage is None else cur.stage_index(stage)  # StageLookupError names the stages
    if stage >= len(cur.stages):
        raise StartError(f"{played}: has {len(cur.stages)} stages; the policy's stage is {stage} (give --stage)",
                         "--on")
    if start not in ("normal", "grasped"):
        raise StartError(f"the start is 'normal' or 'grasped'; got {start!r}")
    if start == "grasped" and cur.task != "pick_and_place":
        raise StartError(f"a grasped start needs a pick_and_place curriculum; this run's task is '{cur.task}' "
                         "(its fingers are blocked)")
    shift = frame_shift_m(trained.robot, cur.robot)
    filmed = episodes if video_episodes is None else min(video_episodes, episodes)
    env = _stage_env_for(played, render=video is not None)  # after every check: nothing to close on a refusal
    env.set_stage(stage)
    has_object = cur.task != "reach"
    frames, successes, in_air, rises = [], [], [], []
    try:
        for k in range(episodes):
            obs, _ = env.reset(seed=seed if k == 0 else None,
                               options={"grasped": True} if start == "grasped" else None)
            z0 = float(obs["achieved_goal"][2])
            in_air.append(bool(obs["desired_goal"][2] > z0 + AIR_GOAL_M))
            top, info = z0, {}
            for _ in range(cur.episode_steps):
                obs, _, _, _, info = env.step(policy.act(in_frame(obs, shift)).astype(np.float32))
                top = max(top, float(obs["achieved_goal"][2]))
                if video is not None and k < filmed:
                    frames.append(env.render())
            successes.append(float(info.get("is_success", 0.0)))
            rises.append(top - z0)
            if progress is not None:
                progress(k + 1, episodes)
    finally:
        env.close()
    out = {"run": str(root), "policy": _relative(policy.source, root), "stage": stage, "stage_name": cur.stages[stage].name,
           "episodes": episodes, "success": float(np.mean(successes))}
    if start != "normal":
        out["start"] = start
    if on is not None:
        out["on"] = str(on)
        out["robot"] = cur.robot
        if shift is not None:
            out["frame_shift_m"] = [round(float(v), 6) for v in shift]
    if has_object:
        ok, air = np.array(successes), np.array(in_air)
        out["goals"] = {name: {"episodes": int(mask.sum()), "success": float(ok[mask].mean()) if mask.any() else None}
                        for name, mask in (("table", ~air), ("air", air))}
        out["cube_lifted"] = float(np.mean(np.array(rises) > LIFTED_M))
    if video is not None:
        write_video(Path(video), frames, fps=int(round(1.0 / 0.04)))
        out["video"] = str(video)
        out["video_episodes"] = filmed
    return out


def write_video(path: Path, frames: list[np.ndarray], fps: int) -> None:
    """mp4 through imageio's ffmpeg plug-in (package imageio-ffmpeg); written atomically."""
    import contextlib
    import os

    try:
        import imageio.v2 as imageio
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        raise PolicyError("--video needs the imageio-ffmpeg package: pip install imageio-ffmpeg") from None
    tmp = path.with_name(f".{path.stem}.tmp{os.getpid()}{path.suffix}")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with imageio.get_writer(tmp, fps=fps, macro_block_size=1) as w:
            for f in frames:
                w.append_data(f)
        os.replace(tmp, path)
    except (OSError, RuntimeError, ValueError) as e:
        with contextlib.suppress(OSError):  # NotADirectoryError too, where the parent is a file
            tmp.unlink()
        raise PolicyError(f"--video {path}: cannot write the video: {e}") from None
