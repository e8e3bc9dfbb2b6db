"""`coher-kit compile`: write each stage's MJCF scene with its assets."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

DEFAULT_OUT = Path("scenes")


def register(app: typer.Typer) -> None:
    @app.command("compile")
    def compile_(
        file: Annotated[Path, typer.Argument(help="curriculum YAML file", show_default=False)],
        out: Annotated[Path, typer.Option("--out", help="export root (stage files go to <out>/<curriculum>/)")] = DEFAULT_OUT,
        stage: Annotated[int | None, typer.Option("--stage", help="only this stage index")] = None,
    ) -> None:
        """Compile every stage (or one) into MuJoCo scenes; meshes are shared under <out>/assets."""
        from coher_kit.curriculum.loader import load_curriculum
        from coher_kit.curriculum.problems import CurriculumError
        from coher_kit.sim.compiler import CompileError, check_stage_index
        from coher_kit.sim.export import write_scenes

        try:
            cur = load_curriculum(file)
            stages = None if stage is None else [check_stage_index(cur, stage)]
            paths = write_scenes(cur, out, stages)
        except (CurriculumError, CompileError) as e:
            typer.echo(f"{file}: {e}" if isinstance(e, CompileError) else str(e), err=True)
            raise typer.Exit(1) from None
        except OSError as e:
            typer.echo(f"{e.filename or out}: {e.strerror or e}", err=True)
            raise typer.Exit(1) from None
        for p in paths:
            typer.echo(f"wrote {p}")
        if not paths:
            typer.echo(f"{out}: scenes already up to date")
