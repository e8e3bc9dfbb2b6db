"""`coher-kit compile`: write each stage's MJCF scene with its assets."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from coher_kit.cliutil import STAGE_METAVAR, examples, fail, stage_option

DEFAULT_OUT = Path("scenes")


def register(app: typer.Typer) -> None:
    @app.command("compile", epilog=examples("coher-kit compile curricula/push.yaml",
                                            "coher-kit compile curricula/push.yaml --out /tmp/scenes --stage open_table"))
    def compile_(
        file: Annotated[Path, typer.Argument(help="curriculum YAML file", show_default=False, metavar="FILE")],
        out: Annotated[Path, typer.Option("--out", metavar="DIR",
                                          help="export root (stage files go to <out>/<curriculum>/)")] = DEFAULT_OUT,
        stage: Annotated[str | None, typer.Option("--stage", metavar=STAGE_METAVAR,
                                                  help="only this stage: its number (from 0) or its name")] = None,
    ) -> None:
        """Compile every stage (or one) into MuJoCo scenes; meshes are shared under <out>/assets."""
        from coher_kit.curriculum.loader import load_curriculum
        from coher_kit.curriculum.problems import CurriculumError
        from coher_kit.sim.compiler import CompileError
        from coher_kit.sim.export import write_scenes

        try:
            cur = load_curriculum(file)
            index = stage_option(cur, stage)
            paths = write_scenes(cur, out, None if index is None else [index])
        except CurriculumError as e:
            fail(str(e))
        except CompileError as e:
            fail(f"{file}: {e}")
        except OSError as e:
            fail(f"{e.filename or out}: {e.strerror or e}")
        for p in paths:
            typer.echo(f"wrote {p}")
        if not paths:
            typer.echo(f"{out}: scenes already up to date")
