"""`coher-kit validate` and `coher-kit schema`."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer



def register(app: typer.Typer) -> None:
    @app.command()
    def validate(
        files: Annotated[list[Path], typer.Argument(help="curriculum YAML files", show_default=False)],
        format: Annotated[str, typer.Option("--format", help="text or json")] = "text",
        quiet: Annotated[bool, typer.Option("--quiet", "-q", help="print errors only, no warnings")] = False,
    ) -> None:
        """Check curriculum files: schema and geometry. Exit 0 valid, 1 invalid, 2 usage error."""
        from coher_kit.curriculum.loader import check_file

        if format not in ("text", "json"):
            raise typer.BadParameter(f"'{format}' is not one of: text, json", param_hint="--format")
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

    @app.command()
    def schema(
        check: Annotated[bool, typer.Option("--check", help="fail if the schema file is stale")] = False,
        out: Annotated[Path, typer.Option("--out", help="schema file to write or check")] = None,
    ) -> None:
        """Write schemas/curriculum.schema.json from the models (or check it is current); by default
        the source checkout's, from any folder."""
        from coher_kit.curriculum.schema import REFRESH_COMMAND, default_schema_path, schema_is_current, write_schema

        path = out or default_schema_path()
        if check:
            if not schema_is_current(path):
                typer.echo(f"{path}: stale or missing; refresh it with `{REFRESH_COMMAND}`", err=True)
                raise typer.Exit(1)
            typer.echo(f"{path}: up to date")
            return
        if path.is_dir():
            typer.echo(f"{path}: is a directory; give the schema file's name", err=True)
            raise typer.Exit(1)
        try:
            typer.echo(f"wrote {write_schema(path)}")
        except OSError as e:
            typer.echo(f"{path}: cannot write the schema: {e.strerror or e}", err=True)
            raise typer.Exit(1) from None
