"""`coher-kit train` and `coher-kit evaluate` (heavy imports inside the command bodies)."""

from __future__ import annotations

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
    @app.command("train")
    def train(
        file: Annotated[Path, typer.Argument(help="curriculum YAML file", show_default=False)],
        method: Annotated[Optional[str], typer.Option("--method", help="coher (default), or a baseline on the last stage: her, hgg, cher")] = None,
        seed: Annotated[Optional[int], typer.Option("--seed", help="random seed (default 0)")] = None,
        run_dir: Annotated[Optional[Path], typer.Option("--run-dir", help="run directory (default runs/<curriculum>-<method>-s<seed>)")] = None,
        device: Annotated[Optional[str], typer.Option("--device", help="cpu or cuda (default: cuda when present)")] = None,
        max_episodes: Annotated[Optional[int], typer.Option("--max-episodes", help="episode budget")] = None,
        config: Annotated[Optional[Path], typer.Option("--config", help="YAML file of config overrides")] = None,
        resume: Annotated[bool, typer.Option("--resume", help="continue the run in --run-dir from its last checkpoint")] = False,
        progress: Annotated[bool, typer.Option("--progress/--no-progress", help="show a progress bar")] = True,
    ) -> None:
        """Train DDPG+HER on a curriculum, shifting stages with COHER (or HER on the last stage)."""
        from coher_kit.curriculum.problems import CurriculumError
        from coher_kit.train.api import prepare_training
        from coher_kit.train.config import ConfigError
        from coher_kit.train.rundir import RunDirError
        from coher_kit.train.trainer import INTERRUPTED_MESSAGE, TERMINATED_MESSAGE, TrainingError

        if device is not None and device not in ("cpu", "cuda"):
            _fail(f"--device: unknown device '{device}' (cpu or cuda)")
        if max_episodes is not None and max_episodes <= 0:
            _fail(f"--max-episodes: must be positive, got {max_episodes}")
        if seed is not None and seed < 0:
            _fail(f"--seed: must be 0 or more, got {seed}")
        bar = None
        try:
            trainer = prepare_training(file, method, seed, run_dir, device, max_episodes, config, resume)
        except (CurriculumError, ConfigError, RunDirError, ValueError) as e:
            _fail(str(e))
        except OSError as e:
            _fail(f"{e.filename or file}: {e.strerror or e}")
        except KeyboardInterrupt:
            _fail("interrupted while setting up; no training happened")
        root = trainer.run_dir.root
        typer.echo(f"{'resuming' if resume else 'training'} {trainer.task.name} with {trainer.cfg.method} "
                   f"(seed {trainer.cfg.seed}, device {trainer.device}) in {root}")
        try:
            if progress:
                bar = _Progress(trainer.task.stage_names, trainer.cfg.max_episodes, trainer.state.episodes)
                trainer.reporter = bar
                with bar:
                    result = trainer.run()
            else:
                result = trainer.run()
        except TrainingError as e:
            _fail(str(e))
        except KeyboardInterrupt:
            _fail(f"interrupted twice: stopped without saving; the last checkpoint in {root / 'checkpoints'} is intact")
        finally:
            trainer.close()
        if result.interrupted:
            message = TERMINATED_MESSAGE if result.stop_signal == signal.SIGTERM else INTERRUPTED_MESSAGE
            typer.echo(message.format(episodes=result.state.episodes), err=True)
            raise typer.Exit(128 + result.stop_signal)
        s = result.state
        shifts = ", ".join(str(x.episodes) for x in result.shifts) or "none"
        verdict = "passed every stage" if result.solved else f"stopped at the budget on stage {s.stage} '{trainer.task.stage_names[s.stage]}'"
        typer.echo(f"{verdict} after {s.episodes} episodes ({result.env_steps} env steps, {result.wall_s:.0f} s); "
                   f"shifts at episodes: {shifts}")
        typer.echo(f"wrote {root}")

    @app.command("evaluate")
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
