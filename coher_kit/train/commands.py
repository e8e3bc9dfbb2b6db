"""`coher-kit train` and `coher-kit evaluate` (heavy imports inside the command bodies)."""

from __future__ import annotations

import json
import signal
from pathlib import Path
from typing import Annotated, Optional

import typer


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


def _fail(message: str) -> None:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(1)


def register(app: typer.Typer) -> None:
    app.command("train")(train)
    app.command("evaluate")(evaluate)
    app.command("recipes")(recipes)
    config_app = typer.Typer(help="Training configs: the resolved settings of a recipe, profile and file.",
                             no_args_is_help=True)
    config_app.command("show")(config_show)
    app.add_typer(config_app, name="config")


def _check_recipe_and_runtime(recipe: str | None, runtime: str | None) -> None:
    """Unknown names are usage errors (exit 2), told before anything is loaded."""
    from coher_kit.train.recipes import UNKNOWN_RECIPE, recipe_names
    from coher_kit.train.runtime import UNKNOWN_PROFILE, profile_names

    if recipe is not None and recipe not in recipe_names():
        typer.echo(f"error: {UNKNOWN_RECIPE.format(name=recipe, known=' or '.join(recipe_names()))}", err=True)
        raise typer.Exit(2)
    if runtime is not None and runtime not in profile_names():
        typer.echo(f"error: {UNKNOWN_PROFILE.format(name=runtime, known=', '.join(profile_names()))}", err=True)
        raise typer.Exit(2)


def _parse_sets(sets: list[str] | None) -> dict:
    """--set KEY=VALUE options as values; a malformed one is a usage error (exit 2)."""
    from coher_kit.train.config import ConfigError, parse_sets

    try:
        return parse_sets(sets)
    except ConfigError as e:
        typer.echo(f"error: {e}", err=True)
        raise typer.Exit(2) from None


def _check_train_options(device: str | None, max_episodes: int | None, seed: int | None) -> None:
    if device is not None and device not in ("cpu", "cuda"):
        _fail(f"--device: unknown device '{device}' (cpu or cuda)")
    if max_episodes is not None and max_episodes <= 0:
        _fail(f"--max-episodes: must be positive, got {max_episodes}")
    if seed is not None and seed < 0:
        _fail(f"--seed: must be 0 or more, got {seed}")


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
        _fail(str(e))
    except KeyboardInterrupt:
        _fail(f"interrupted twice: stopped without saving; the last checkpoint in {root / 'checkpoints'} is intact")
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
    typer.echo(f"{verdict} after {s.episodes} episodes ({result.env_steps} env steps, {result.wall_s:.0f} s); "
               f"shifts at episodes: {shifts}")
    typer.echo(f"wrote {trainer.run_dir.root}")


def train(
    file: Annotated[Path, typer.Argument(help="curriculum YAML file", show_default=False)],
    method: Annotated[Optional[str], typer.Option("--method", help="coher (default), or a baseline on the last stage: her, hgg, cher")] = None,
    recipe: Annotated[Optional[str], typer.Option("--recipe", help="a named set of settings: fast (default) or paper; see coher-kit recipes")] = None,
    seed: Annotated[Optional[int], typer.Option("--seed", help="random seed (default 0)")] = None,
    run_dir: Annotated[Optional[Path], typer.Option("--run-dir", help="run directory (default runs/<curriculum>-<method>-s<seed>)")] = None,
    device: Annotated[Optional[str], typer.Option("--device", help="cpu or cuda (default: cuda when present)")] = None,
    max_episodes: Annotated[Optional[int], typer.Option("--max-episodes", help="episode budget")] = None,
    config: Annotated[Optional[Path], typer.Option("--config", help="YAML file of config overrides (over the recipe and the runtime profile)")] = None,
    runtime: Annotated[Optional[str], typer.Option("--runtime", help="runtime profile: auto (default: from the cores), standard or one-core")] = None,
    sets: Annotated[Optional[list[str]], typer.Option("--set", help="KEY=VALUE config value over --config, e.g. --set n_step=3 (repeatable)")] = None,
    resume: Annotated[bool, typer.Option("--resume", help="continue the run in --run-dir from its last checkpoint, with its recorded config")] = False,
    progress: Annotated[bool, typer.Option("--progress/--no-progress", help="show a progress bar")] = True,
) -> None:
    """Train DDPG+HER on a curriculum, shifting stages with COHER (or HER on the last stage)."""
    from coher_kit.curriculum.problems import CurriculumError
    from coher_kit.train.api import prepare_training
    from coher_kit.train.config import ConfigError
    from coher_kit.train.rundir import RunDirError

    _check_recipe_and_runtime(recipe, runtime)
    _check_train_options(device, max_episodes, seed)
    values = _parse_sets(sets)
    try:
        trainer = prepare_training(file, method, seed, run_dir, device, max_episodes, config, resume,
                                   recipe=recipe, runtime=runtime, sets=values)
    except (CurriculumError, ConfigError, RunDirError, ValueError) as e:
        _fail(str(e))
    except OSError as e:
        _fail(f"{e.filename or file}: {e.strerror or e}")
    except KeyboardInterrupt:
        _fail("interrupted while setting up; no training happened")
    recipe_name = trainer.run_dir.recipe_of(trainer.run_dir.root) or "none recorded"
    typer.echo(f"{'resuming' if resume else 'training'} {trainer.task.name} with {trainer.cfg.method} "
               f"(recipe {recipe_name}, seed {trainer.cfg.seed}, device {trainer.device}) in {trainer.run_dir.root}")
    _tell_result(trainer, _run(trainer, progress))


def evaluate(
    run: Annotated[Path, typer.Argument(help="run directory written by coher-kit train", show_default=False)],
    stage: Annotated[Optional[int], typer.Option("--stage", help="stage index (default: the policy's stage)")] = None,
    episodes: Annotated[int, typer.Option("--episodes", help="test rollouts")] = 100,
    video: Annotated[Optional[Path], typer.Option("--video", help="also write an mp4 of the rollouts")] = None,
    policy: Annotated[str, typer.Option("--policy", help="final or best")] = "final",
) -> None:
    """Success rate of a saved policy on a stage (deterministic rollouts, success at the last step)."""
    import json

    from coher_kit.curriculum.problems import CurriculumError
    from coher_kit.train.api import PolicyError, evaluate_run

    if policy not in ("final", "best"):
        _fail(f"--policy: unknown policy '{policy}' (final or best)")
    if episodes <= 0:
        _fail(f"--episodes: must be positive, got {episodes}")
    if not run.is_dir():
        _fail(f"{run}: no such run directory")
    if video is not None and video.suffix.lower() != ".mp4":  # checked before the rollouts are played
        _fail(f"--video {video}: the video is an mp4; give a file name ending in .mp4")
    if video is not None and video.is_dir():
        _fail(f"--video {video}: is a directory; give a file name ending in .mp4")
    try:
        out = evaluate_run(run, stage, episodes, video, policy)
    except (PolicyError, CurriculumError) as e:
        _fail(str(e))
    typer.echo(json.dumps(out))


def recipes() -> None:
    """List the shipped recipes: name, what it is, what it measured (the default first)."""
    from coher_kit.train.recipes import DEFAULT_RECIPE, load_recipe, recipe_names

    for name in recipe_names():
        r = load_recipe(name)
        typer.echo(f"{name}{' (default)' if name == DEFAULT_RECIPE else ''}: {r.summary}")
        typer.echo(f"  measured: {r.result}")
        typer.echo(f"  sets: {', '.join(f'{k}={v}' for k, v in r.values.items()) or 'nothing (every default)'}")


def config_show(
    recipe: Annotated[Optional[str], typer.Option("--recipe", help="fast (default) or paper")] = None,
    config: Annotated[Optional[Path], typer.Option("--config", help="YAML file of config overrides")] = None,
    method: Annotated[Optional[str], typer.Option("--method", help="coher (default), her, hgg or cher")] = None,
    runtime: Annotated[Optional[str], typer.Option("--runtime", help="auto (default), standard or one-core")] = None,
    sets: Annotated[Optional[list[str]], typer.Option("--set", help="KEY=VALUE config value over --config (repeatable)")] = None,
) -> None:
    """Print the config a new run would use, by section (defaults < recipe < runtime profile < --config < --set)."""
    from coher_kit.train.api import compose_config
    from coher_kit.train.config import METHODS, SECTIONS, ConfigError, by_section, load_overrides

    _check_recipe_and_runtime(recipe, runtime)
    if method is not None and method not in METHODS:
        typer.echo(f"error: --method: unknown method '{method}' (choose {', '.join(METHODS)})", err=True)
        raise typer.Exit(2)
    cli = {**_parse_sets(sets), **({"method": method} if method else {})}
    try:
        overrides = load_overrides(config) if config is not None else {}
        cfg, name, profile, chosen = compose_config(recipe, runtime, overrides, str(config or "command line"), **cli)
    except ConfigError as e:
        _fail(str(e))
    typer.echo(f"# recipe {name}, runtime profile {profile} ({chosen})" + (f", overrides from {config}" if config else ""))
    for section, values in by_section(cfg.model_dump(mode="json")).items():
        typer.echo(f"{section}:  # {SECTIONS[section]}")
        for key, value in values.items():
            typer.echo(f"  {key}: {json.dumps(value)}")
