"""`coher-kit validate`, `coher-kit schema` and `coher-kit curriculum generate`."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Literal, Optional

import typer

from coher_kit.cliutil import Command, choices, examples, fail


GENERATE_HELP = """Write a curriculum that leads up to FINAL (a curriculum file with one stage, the final
environment): `add` brings in the obstacles one at a time, least blocking first; `grow` grows
every obstacle from the open table to its final size; `ramp` is add's order with each obstacle
entering at half size. Each stage gets a comment saying how it was derived; the last stage is
FINAL's."""


def register(app: typer.Typer) -> None:
    curriculum_app = typer.Typer(help="Curricula made from other files: generate.", no_args_is_help=True,
                                 rich_markup_mode=None)
    app.add_typer(curriculum_app, name="curriculum")
    _generate_command(curriculum_app)

    @app.command(epilog=examples("coher-kit validate curricula/push.yaml",
                                 "coher-kit validate -q curricula/*.yaml",
                                 "coher-kit validate --format json curricula/push.yaml > problems.json"))
    def validate(
        files: Annotated[list[Path], typer.Argument(help="curriculum YAML files", show_default=False, metavar="FILE")],
        format: Annotated[Literal["text", "json"], typer.Option(
            "--format", metavar=choices(("text", "json")), help="problems as text lines or as JSON for tools")] = "text",
        quiet: Annotated[bool, typer.Option("--quiet", "-q", help="print errors only, no warnings")] = False,
    ) -> None:
        """Check curriculum files: schema and geometry. Exit 0 valid, 1 invalid, 2 usage error.

        Each problem is one line, FILE:LINE: yaml.path: message."""
        from coher_kit.curriculum.loader import check_file

        results = []
        for f in files:
            cur, problems = check_file(f)
            results.append((str(f), cur is not None, problems))
        if format == "json":
            doc = [
                {"file": f, "valid": ok, "problems": [p.as_dict() for p in probs]} for f, ok, probs in results
            ]
            typer.echo(json.dumps(doc, indent=2))
        else:
            for f, ok, probs in results:
                for p in probs:
                    if p.severity == "error" or not quiet:
                        typer.echo(p.format(), err=p.severity == "error")
                n_err = sum(p.severity == "error" for p in probs)
                n_warn = len(probs) - n_err
                status = "valid" if ok else "INVALID"
                typer.echo(f"{f}: {status} (errors: {n_err}, warnings: {n_warn})", err=not ok)
        raise typer.Exit(0 if all(ok for _, ok, _ in results) else 1)

    @app.command(epilog=examples("coher-kit schema", "coher-kit schema --check"))
    def schema(
        check: Annotated[bool, typer.Option("--check", help="fail if the schema file is stale")] = False,
        out: Annotated[Path | None, typer.Option("--out", metavar="FILE", help="schema file to write or check")] = None,
    ) -> None:
        """Write schemas/curriculum.schema.json from the models (or check it is current); by default
        the source checkout's, from any folder."""
        from coher_kit.curriculum.schema import REFRESH_COMMAND, default_schema_path, schema_is_current, write_schema

        path = out or default_schema_path()
        if check:
            if not schema_is_current(path):
                fail(f"{path}: stale or missing; refresh it with `{REFRESH_COMMAND}`")
            typer.echo(f"{path}: up to date")
            return
        if path.is_dir():
            fail(f"{path}: is a directory; give the schema file's name")
        try:
            typer.echo(f"wrote {write_schema(path)}")
        except OSError as e:
            fail(f"{path}: cannot write the schema: {e.strerror or e}")


def _generate_command(curriculum_app: typer.Typer) -> None:
    @curriculum_app.command("generate", cls=Command, help=GENERATE_HELP,
                            short_help="a curriculum leading up to a final environment (add, grow or ramp)",
                            epilog=examples("coher-kit curriculum generate curricula/final/push.yaml --out push_add.yaml",
                                            "coher-kit curriculum generate curricula/final/push.yaml --out push_grow.yaml "
                                            "--strategy grow --stages 5"))
    def generate(
        final: Annotated[Path, typer.Argument(help="curriculum file with one stage", show_default=False, metavar="FINAL")],
        out: Annotated[Path, typer.Option("--out", metavar="FILE.yaml", help="the curriculum file to write",
                                          show_default=False)],
        stages: Annotated[Optional[int], typer.Option("--stages", metavar="N", help="stages in all, the final one included "
                          "(add: 2 to obstacles + 1, default obstacles + 1; grow: default 4; ramp: obstacles + 2)")] = None,
        strategy: Annotated[str, typer.Option("--strategy", help="how the stages are derived",
                                              metavar=choices(("add", "grow", "ramp")))] = "add",
        seed: Annotated[int, typer.Option("--seed", metavar="N", help="seed of the cube-to-goal segments sampled to measure blocking")] = 0,
    ) -> None:
        from coher_kit.curriculum.generate import GenerateError, OptionError
        from coher_kit.curriculum.generate import generate as run
        from coher_kit.curriculum.problems import CurriculumError

        try:
            path = run(final, out, strategy, stages, seed)
        except OptionError as e:
            fail(str(e), 2)
        except CurriculumError as e:
            fail("\n".join(p.format() for p in e.problems if p.severity == "error"))
        except GenerateError as e:
            fail(str(e))
        typer.echo(f"wrote {path}")
