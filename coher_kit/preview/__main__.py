"""`python -m coher_kit.preview FILE ...`: the same command as `coher-kit preview`."""

import typer

from coher_kit.preview.commands import register

app = typer.Typer(add_completion=False, pretty_exceptions_enable=False)
register(app)

if __name__ == "__main__":
    app()
