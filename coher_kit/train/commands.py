"""`coher-kit train` and `coher-kit evaluate` (heavy imports inside the command bodies)."""

from __future__ import annotations

import json
import signal
from pathlib import Path
from typing import Annotated, Literal, Optional

import typer

from coher_kit.cliutil import STAGE_METAVAR, Command, bad_value, choices, command_path, examples, fail
from coher_kit.train import METHODS, Method


class _Progress:
    """A rich progress bar: stage, episodes, last test success, episodes/s, ETA (with a budget)."""

    def __init__(self, stage_names: tuple[str, ...], budget: int | None, start: int):
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

        self.names = stage_names
        self.progress = Progress(
            TextColumn("[bold]{task.fields[stage]}"), BarColumn(), TextColumn("{task.completed:>7.0f} ep"),
            TextColumn("success {task.fields[success]}"), TextColumn("{task.fields[rate]} ep/s"),
            TimeElapsedColumn(), TimeRemainingColumn(), transient=False)
        self.task = self.progress.add_task("train", total=budget, completed=start, stage=self._stage(None),
                                           success="  -  ", rate="  - ")

    def _stage(self, i: int | None) -> str:
        # stage indices from 0, as compile, evaluate --stage and metrics.csv number them
        return "stage -" if i is None else f"stage {i} {self.names[i]} ({i + 1} of {len(self.names)})"

    def __call__(self, row: dict) -> None:
        extra = {"success": f"{row['success']:.2f}"} if row["kind"] == "evaluation" else {}
        self.progress.update(self.task, completed=row["episodes"], stage=self._stage(row["stage"]),
                             rate=f"{row['episodes_per_s']:.1f}", **extra)

    def __enter__(self):
        self.progress.start()
        return self

    def __exit__(self, *exc):
        self.progress.stop()


def register(app: typer.Typer) -> None:
    app.command("train", epilog=examples(
        "coher-kit train curricula/reach_wall.yaml",
        "coher-kit train curricula/push.yaml --method her --seed 3 --recipe paper --run-dir runs/push-her-s3",
        "coher-kit train curricula/push.yaml --run-dir runs/push-her-s3 --resume --max-episodes 30000"))(train)
    app.command("evaluate", epilog=examples(
        "coher-kit evaluate runs/reach_wall-coher-s0",
        "coher-kit evaluate runs/push-coher-s0 --stage open_table --episodes 20 --policy best",
        "coher-kit evaluate runs/push-coher-s0 --video push.mp4 --video-episodes 5 2> summary.txt > result.json"))(evaluate)
    app.command("recipes", epilog=examples("coher-kit recipes"))(recipes)
    config_app = typer.Typer(help="Training configs: the resolved settings of a recipe, profile and file.",
                             no_args_is_help=True, rich_markup_mode=None)
    config_app.command("show", cls=Command, epilog=examples("coher-kit config show --recipe paper --set n_step=3"))(config_show)
    app.add_typer(config_app, name="config")


def _check_recipe_and_runtime(recipe: str | None, runtime: str | None) -> None:
    """Unknown names are usage errors (exit 2), told before anything is loaded."""
    from coher_kit.train.recipes import UNKNOWN_RECIPE, recipe_names
    from coher_kit.train.runtime import UNKNOWN_PROFILE, profile_names

    if recipe is not None and recipe not in recipe_names():
        bad_value("--recipe", UNKNOWN_RECIPE.format(name=recipe, known=" or ".join(recipe_names())))
    if runtime is not None and runtime not in profile_names():
        bad_value("--runtime", UNKNOWN_PROFILE.format(name=runtime, known=", ".join(profile_names())))


def _parse_sets(sets: list[str] | None) -> dict:
    """--set KEY=VALUE options as values; a malformed one is a usage error (exit 2)."""
    from coher_kit.train.config import ConfigError, parse_sets

    try:
        return parse_sets(sets)
    except ConfigError as e:
        bad_value("--set", str(e))


def _run(trainer, progress: bool):
    """Train with or without the progress bar; one line on divergence or a second Ctrl-C."""
    from coher_kit.train.trainer import TrainingError

    root = trainer.run_dir.root
    try:
        if not progress:
            return trainer.run()
        bar = _Progress(trainer.task.stage_names, trainer.cfg.max_episodes, trainer.state.episodes)
        trainer.reporter = bar
        with bar:
            return trainer.run()
    except TrainingError as e:
        fail(str(e))
    except KeyboardInterrupt:
        fail(f"interrupted twice: stopped without saving; the last checkpoint in {root / 'checkpoints'} is intact")
    finally:
        trainer.close()


def _tell_result(trainer, result) -> None:
    """The verdict line and where the run is; exit 128 + signal for a stopped run."""
    from coher_kit.train.trainer import INTERRUPTED_MESSAGE, TERMINATED_MESSAGE

    if result.interrupted:
        message = TERMINATED_MESSAGE if result.stop_signal == signal.SIGTERM else INTERRUPTED_MESSAGE
        typer.echo(message.format(episodes=result.state.episodes), err=True)
        raise typer.Exit(128 + result.stop_signal)
    s = result.state
    shifts = ", ".join(str(x.episodes) for x in result.shifts) or "none"
    verdict = ("passed every stage" if result.solved
               else f"stopped at the budget on stage {s.stage} '{trainer.task.stage_names[s.stage]}'")
    if isinstance(getattr(s, "s", None), float):  # --difficulty auto
        verdict += f" at difficulty s = {s.s:g}"
    typer.echo(f"{verdict} after {s.episodes} episodes ({result.env_steps} env steps, {result.wall_s:.0f} s); "
               f"shifts at episodes: {shifts}")
    typer.echo(f"wrote {trainer.run_dir.root}")


def train(
    file: Annotated[Path, typer.Argument(help="curriculum YAML file", show_default=False, metavar="FILE")],
    method: Annotated[Optional[Method], typer.Option("--method", metavar=choices(METHODS), help="coher (default), or a baseline on the last stage: her, hgg, cher")] = None,
    recipe: Annotated[Optional[str], typer.Option("--recipe", metavar="NAME", help="a named set of settings: fast (default) or paper; see coher-kit recipes")] = None,
    seed: Annotated[Optional[int], typer.Option("--seed", min=0, metavar="S", help="random seed (default 0)")] = None,
    run_dir: Annotated[Optional[Path], typer.Option("--run-dir", metavar="DIR", help="run directory (default runs/<curriculum>-<method>-s<seed>)")] = None,
    device: Annotated[Optional[Literal["cpu", "cuda"]], typer.Option("--device", metavar=choices(("cpu", "cuda")), help="learner device (default: cuda when present)")] = None,
    max_episodes: Annotated[Optional[int], typer.Option("--max-episodes", min=1, metavar="N", help="episode budget")] = None,
    config: Annotated[Optional[Path], typer.Option("--config", metavar="FILE", help="YAML file of config overrides (over the recipe and the runtime profile)")] = None,
    runtime: Annotated[Optional[str], typer.Option("--runtime", metavar="NAME", help="runtime profile: auto (default: from the cores), standard or one-core")] = None,
    sets: Annotated[Optional[list[str]], typer.Option("--set", metavar="KEY=VALUE", help="config value over --config, e.g. --set n_step=3 (repeatable)")] = None,
    resume: Annotated[bool, typer.Option("--resume", help="continue the run in --run-dir from its last checkpoint, with its recorded config")] = False,
    progress: Annotated[bool, typer.Option("--progress/--no-progress", help="show a progress bar")] = True,
    difficulty: Annotated[Optional[Literal["stages", "auto"]], typer.Option(
        "--difficulty", metavar=choices(("stages", "auto")), help="stages (default): the curriculum's stages; auto: the last "
        "stage only, its obstacles scaled by one knob s from 0 (open table) to 1, raised when test success "
        "reaches delta and lowered when a raise makes it collapse")] = None,
) -> None:
    """Train DDPG+HER on a curriculum, shifting stages with COHER (or HER on the last stage).

    One process at a time writes a run directory: a second one is refused (exit 1)."""
    from coher_kit.curriculum.problems import CurriculumError
    from coher_kit.train.api import prepare_training
    from coher_kit.train.config import ConfigError
    from coher_kit.train.rundir import RunDirError

    _check_recipe_and_runtime(recipe, runtime)
    values = _parse_sets(sets)
    try:
        trainer = prepare_training(file, method, seed, run_dir, device, max_episodes, config, resume,
                                   recipe=recipe, runtime=runtime, sets=values, difficulty=difficulty)
    except (CurriculumError, ConfigError, RunDirError, ValueError) as e:
        fail(str(e))
    except OSError as e:
        fail(f"{e.filename or file}: {e.strerror or e}")
    except KeyboardInterrupt:
        fail("interrupted while setting up; no training happened")
    if trainer.run_dir.lock_note:
        typer.echo(f"note: {command_path()}: {trainer.run_dir.lock_note}", err=True)
    recipe_name = trainer.run_dir.recipe_of(trainer.run_dir.root) or "none recorded"
    each = " per stage" if trainer.cfg.demo_stages == "each" else ""
    demos = f", {trainer.cfg.demo_episodes} demonstrations{each}" if trainer.demos is not None else ""
    typer.echo(f"{'resuming' if resume else 'training'} {trainer.task.name} with {trainer.cfg.method} "
               f"(recipe {recipe_name}, seed {trainer.cfg.seed}{demos}, device {trainer.device}) in {trainer.run_dir.root}")
    _tell_result(trainer, _run(trainer, progress))


def evaluate(
    run: Annotated[Path, typer.Argument(help="run directory written by coher-kit train", show_default=False, metavar="RUN")],
    stage: Annotated[Optional[str], typer.Option(
        "--stage", metavar=STAGE_METAVAR, help="stage number (from 0) or name (default: the policy's stage)")] = None,
    episodes: Annotated[int, typer.Option("--episodes", min=1, metavar="K", help="test rollouts")] = 100,
    video: Annotated[Optional[Path], typer.Option("--video", metavar="OUT.mp4", help="also write an mp4 of the first rollouts")] = None,
    video_episodes: Annotated[int, typer.Option(
        "--video-episodes", min=1, metavar="K", help="rollouts the video shows (the first K of --episodes)")] = 3,
    policy: Annotated[Literal["final", "best", "latest"], typer.Option(
        "--policy", metavar=choices(("final", "best", "latest")),
        help="the last policy saved, the best-scoring one, or the latest checkpoint's (a run still going)")] = "final",
    start: Annotated[Literal["normal", "grasped"], typer.Option(
        "--start", metavar=choices(("normal", "grasped")),
        help="how episodes start: as in training's tests, or with the cube already grasped (pick-and-place)")] = "normal",
    on: Annotated[Optional[Path], typer.Option(
        "--on", metavar="FILE", help="play on another curriculum of the same task (e.g. the Panda version of a "
        "Fetch curriculum; the policy observes its own robot's frame)")] = None,
    progress: Annotated[bool, typer.Option("--progress/--no-progress", help="show a progress bar on stderr")] = True,
) -> None:
    """Success rate of a saved policy on a stage (deterministic rollouts, success at the last step).

    With an object, also the success on goals on the table and in the air, and the share of
    episodes that lifted the cube more than 5 cm.

    Prints the result as one JSON line on stdout (for tools) and a summary line for a person
    on stderr."""
    import json

    from coher_kit.curriculum.models import StageLookupError
    from coher_kit.curriculum.problems import CurriculumError
    from coher_kit.train.api import PolicyError, StartError, evaluate_run

    if not run.is_dir():
        fail(f"{run}: no such run directory")
    if video is not None and video.suffix.lower() != ".mp4":  # checked before the rollouts are played
        bad_value("--video", f"{video}: the video is an mp4; give a file name ending in .mp4")
    if video is not None and video.is_dir():
        bad_value("--video", f"{video}: is a directory; give a file name ending in .mp4")
    try:
        with _EpisodeBar(progress, "evaluate") as bar:
            out = evaluate_run(run, stage, episodes, video, policy, video_episodes=video_episodes, progress=bar,
                               start=start, on=on)
    except StageLookupError as e:
        bad_value("--stage", str(e))
    except StartError as e:
        bad_value(e.option, str(e))
    except (PolicyError, CurriculumError) as e:
        fail(str(e))
    typer.echo(json.dumps(out))
    typer.echo(summary_line(out), err=True)


def summary_line(out: dict) -> str:
    """The person's line beside evaluate's JSON: success, stage, policy, and the video."""
    n = out["episodes"]
    line = (f"{out['run']}: {out['policy']} succeeded in {round(out['success'] * n)}/{n} episodes "
            f"({out['success']:.0%}) on stage {out['stage']} '{out['stage_name']}'")
    if "on" in out:
        line += f" of {out['on']} (robot {out['robot']})"
    if "goals" in out:
        parts = [f"{name} goals {g['success']:.0%} of {g['episodes']}" for name, g in out["goals"].items() if g["episodes"]]
        line += f"; {', '.join(parts)}; cube lifted > 5 cm in {out['cube_lifted']:.0%}"
    if out.get("start") == "grasped":
        line += " (started grasped)"
    if "video" in out:
        line += f"; video of the first {out['video_episodes']} in {out['video']}"
    return line


class _EpisodeBar:
    """A rich progress bar of episodes on stderr (transient), callable as progress(done, total)."""

    def __init__(self, enabled: bool, label: str):
        self.enabled, self.label, self.progress, self.task = enabled, label, None, None

    def __enter__(self):
        if self.enabled:
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

            self.progress = Progress(TextColumn(self.label), BarColumn(), MofNCompleteColumn(), TextColumn("episodes"),
                                     TimeRemainingColumn(), console=Console(stderr=True), transient=True)
            self.progress.start()
        return self

    def __call__(self, done: int, total: int) -> None:
        if self.progress is None:
            return
        if self.task is None:
            self.task = self.progress.add_task(self.label, total=total)
        self.progress.update(self.task, completed=done)

    def __exit__(self, *exc):
        if self.progress is not None:
            self.progress.stop()


def recipes() -> None:
    """List the shipped recipes: name, what it is, what it measured (the default first)."""
    from coher_kit.train.recipes import DEFAULT_RECIPE, load_recipe, recipe_names

    for name in recipe_names():
        r = load_recipe(name)
        typer.echo(f"{name}{' (default)' if name == DEFAULT_RECIPE else ''}: {r.summary}")
        typer.echo(f"  measured: {r.result}")
        typer.echo(f"  sets: {', '.join(f'{k}={v}' for k, v in r.values.items()) or 'nothing (every default)'}")
        for task, part in r.tasks.items():
            if part["config"]:
                typer.echo(f"  on {task} also sets: {', '.join(f'{k}={v}' for k, v in part['config'].items())}")
            if part["result"]:
                typer.echo(f"    measured: {part['result']}")
            for robot, sub in part.get("robots", {}).items():
                typer.echo(f"  on {task} with {robot} also sets: {', '.join(f'{k}={v}' for k, v in sub['config'].items())}")
                if sub["result"]:
                    typer.echo(f"    measured: {sub['result']}")


def config_show(
    recipe: Annotated[Optional[str], typer.Option("--recipe", metavar="NAME", help="fast (default) or paper")] = None,
    config: Annotated[Optional[Path], typer.Option("--config", metavar="FILE", help="YAML file of config overrides")] = None,
    method: Annotated[Optional[Method], typer.Option("--method", metavar=choices(METHODS), help="coher (default), her, hgg or cher")] = None,
    runtime: Annotated[Optional[str], typer.Option("--runtime", metavar="NAME", help="auto (default), standard or one-core")] = None,
    sets: Annotated[Optional[list[str]], typer.Option("--set", metavar="KEY=VALUE", help="config value over --config (repeatable)")] = None,
    curriculum: Annotated[Optional[Path], typer.Option("--curriculum", metavar="FILE", help="the curriculum the run would train on: the recipe's values for its task and robot apply")] = None,
) -> None:
    """Print the config a new run would use, by section (defaults < recipe < runtime profile < --config < --set)."""
    from coher_kit.curriculum.loader import load_curriculum
    from coher_kit.curriculum.problems import CurriculumError
    from coher_kit.train.api import compose_config
    from coher_kit.train.config import SECTIONS, ConfigError, by_section, load_overrides

    _check_recipe_and_runtime(recipe, runtime)
    cli = {**_parse_sets(sets), **({"method": method} if method else {})}
    try:
        cur = load_curriculum(curriculum) if curriculum is not None else None
        task, robot = (cur.task, cur.robot) if cur is not None else (None, None)
        overrides = load_overrides(config) if config is not None else {}
        cfg, name, profile, chosen = compose_config(recipe, runtime, overrides, str(config or "command line"),
                                                    task=task, robot=robot, **cli)
    except (ConfigError, CurriculumError) as e:
        fail(str(e))
    typer.echo(f"# recipe {name}" + (f" for task {task} on {robot}" if task else "") + f", runtime profile {profile} ({chosen})"
               + (f", overrides from {config}" if config else ""))
    for section, values in by_section(cfg.model_dump(mode="json")).items():
        typer.echo(f"{section}:  # {SECTIONS[section]}")
        for key, value in values.items():
            typer.echo(f"  {key}: {json.dumps(value)}")
