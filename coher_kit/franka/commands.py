"""`coher-kit export-franka` and `coher-kit import-franka`."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from coher_kit.franka.mounting import MOUNT_HELP


def _fail(message: str) -> None:
    typer.echo(message, err=True)
    raise typer.Exit(1)


def register(app: typer.Typer) -> None:
    @app.command("export-franka")
    def export_franka_cmd(
        file: Annotated[Path, typer.Argument(help="curriculum YAML file", show_default=False)],
        out: Annotated[Path, typer.Option("--out", help="output folder (created if missing)")],
        stage: Annotated[
            Optional[str],
            typer.Option("--stage", help="stage index (0 = first, as in compile) or stage name; default: the last"),
        ] = None,
        mount: Annotated[Optional[str], typer.Option("--mount", help=MOUNT_HELP)] = None,
    ) -> None:
        """Export a stage as a real-world layout for a Franka: layout.json/csv (Franka base frame),
        a printable measurement sheet (SVG, PDF), meshes (STL, GLB) and a MoveIt planning scene."""
        from coher_kit.curriculum.problems import CurriculumError
        from coher_kit.franka._io import StageError
        from coher_kit.franka.export import export_franka
        from coher_kit.franka.mounting import MountError, parse_mount

        try:
            result = export_franka(file, stage, out, None if mount is None else parse_mount(mount))
        except (CurriculumError, StageError, MountError) as e:
            _fail(str(e))
        except OSError as e:
            _fail(f"{e.filename or out}: cannot write: {e.strerror or e}")
        for w in result.warnings:
            typer.echo(f"warning: {w}", err=True)
        src = result.layout.source
        typer.echo(f"stage {src.stage_index} '{src.stage_name}' of {file}: wrote {len(result.files)} files to {out}")
        for f in result.files:
            typer.echo(f"  {f}")

    @app.command("import-franka")
    def import_franka_cmd(
        layout: Annotated[Path, typer.Argument(help="layout.json written by export-franka, edited after measuring")],
        out: Annotated[
            Optional[Path],
            typer.Option("--out", help="curriculum YAML to write; default: <curriculum>_as_built.yaml beside it"),
        ] = None,
    ) -> None:
        """Turn a measured layout.json back into a one-stage curriculum (positions relative to the
        measured table), to check the policy in simulation on the as-built scene."""
        from coher_kit.franka.export import import_franka
        from coher_kit.franka.importer import LayoutImportError

        if out is not None and out.is_dir():
            _fail(f"--out {out}: is a directory; give the curriculum file's name (e.g. {out / 'as_built.yaml'})")
        try:
            path, warnings = import_franka(layout, out)
        except LayoutImportError as e:
            _fail(str(e))
        except OSError as e:
            _fail(f"{e.filename or out}: cannot write: {e.strerror or e}")
        for w in warnings:
            typer.echo(f"warning: {w}", err=True)
        typer.echo(f"wrote {path}")
