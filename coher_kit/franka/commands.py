"""`coher-kit export-franka` and `coher-kit import-franka`."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from coher_kit.cliutil import STAGE_METAVAR, bad_value, command_path, examples, fail
from coher_kit.franka.mounting import MOUNT_HELP


def register(app: typer.Typer) -> None:
    @app.command("export-franka", epilog=examples(
        "coher-kit export-franka curricula/pick_and_place.yaml --out franka_pp",
        "coher-kit export-franka curricula/push.yaml --out franka_push --stage open_table --mount x=-0.45,yaw=2"))
    def export_franka_cmd(
        file: Annotated[Path, typer.Argument(help="curriculum YAML file", show_default=False, metavar="FILE")],
        out: Annotated[Path, typer.Option("--out", metavar="DIR", help="output folder (created if missing)")],
        stage: Annotated[
            Optional[str],
            typer.Option("--stage", metavar=STAGE_METAVAR, help="stage number (from 0, as in compile) or name; default: the last"),
        ] = None,
        mount: Annotated[Optional[str], typer.Option("--mount", metavar="x=..,y=..,z=..,yaw=..", help=MOUNT_HELP)] = None,
    ) -> None:
        """Export a stage as a real-world layout for a Franka: layout.json/csv (Franka base frame),
        a printable measurement sheet (SVG, PDF), meshes (STL, GLB) and a MoveIt planning scene."""
        from coher_kit.curriculum.problems import CurriculumError
        from coher_kit.franka._io import StageChoiceError, StageError
        from coher_kit.franka.export import export_franka
        from coher_kit.franka.mounting import MountError, parse_mount

        try:
            mounting = None if mount is None else parse_mount(mount)
        except MountError as e:
            bad_value("--mount", str(e))
        try:
            result = export_franka(file, stage, out, mounting)
        except StageChoiceError as e:
            bad_value("--stage", str(e))
        except (CurriculumError, StageError) as e:
            fail(str(e))
        except OSError as e:
            fail(f"{e.filename or out}: cannot write: {e.strerror or e}")
        for n in result.notes:
            typer.echo(f"note: {command_path()}: {n}", err=True)
        for w in result.warnings:
            typer.echo(f"warning: {command_path()}: {w}", err=True)
        src = result.layout.source
        typer.echo(f"stage {src.stage_index} '{src.stage_name}' of {file}: wrote {len(result.files)} files to {out}")
        for f in result.files:
            typer.echo(f"  {f}")

    @app.command("import-franka", epilog=examples(
        "coher-kit import-franka franka_pp/layout.json",
        "coher-kit import-franka franka_pp/layout.json --out as_built.yaml --tolerance-mm 3"))
    def import_franka_cmd(
        layout: Annotated[Path, typer.Argument(help="layout.json written by export-franka, edited after measuring",
                                               metavar="LAYOUT")],
        out: Annotated[
            Optional[Path],
            typer.Option("--out", metavar="FILE", help="curriculum YAML to write; default: <curriculum>_as_built.yaml beside it"),
        ] = None,
        tolerance_mm: Annotated[float, typer.Option(
            "--tolerance-mm", min=0.0, metavar="MM",
            help="measurement tolerance: items measured up to this far beyond the table edge or off the table "
                 "top are taken as on it (moved, with a warning)")] = 5.0,
    ) -> None:
        """Turn a measured layout.json back into a one-stage curriculum (positions relative to the
        measured table), to check the policy in simulation on the as-built scene."""
        from coher_kit.franka.export import import_franka
        from coher_kit.franka.importer import LayoutImportError

        if out is not None and out.is_dir():
            bad_value("--out", f"{out} is a directory; give the curriculum file's name (e.g. {out / 'as_built.yaml'})")
        try:
            path, warnings = import_franka(layout, out, tolerance_mm / 1000.0)
        except LayoutImportError as e:
            fail(str(e))
        except OSError as e:
            fail(f"{e.filename or out}: cannot write: {e.strerror or e}")
        for w in warnings:
            kind = "note" if w.startswith("import read ") else "warning"
            typer.echo(f"{kind}: {command_path()}: {w}", err=True)
        typer.echo(f"wrote {path}")
