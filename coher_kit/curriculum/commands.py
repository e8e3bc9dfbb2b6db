"""`coher-kit validate` and `coher-kit schema`."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Literal

import typer

from coher_kit.cliutil import choices, examples, fail


def register(app: typer.Typer) -> None:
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
