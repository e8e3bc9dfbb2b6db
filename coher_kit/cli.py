"""The `coher-kit` command line: thin typer commands over library functions.

Each command catches the project's errors at the boundary, prints one line and exits non-zero.
Sub-commands of heavier parts live next to their code (`register(app)` functions) and import
their dependencies inside the command body, so `coher-kit validate` starts fast.
"""

from __future__ import annotations

import typer

app = typer.Typer(
    name="coher-kit",
    help="Author, check, preview and train COHER environment curricula.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

# Sub-command modules register here (each defines `register(app: typer.Typer) -> None`).
_COMMAND_MODULES = (
    "coher_kit.curriculum.commands",
    "coher_kit.sim.commands",
    "coher_kit.preview.commands",
    "coher_kit.train.commands",
    "coher_kit.sweep.commands",
    "coher_kit.sweep.results_commands",
    "coher_kit.franka.commands",
    "coher_kit.analysis.commands",
)


def _register_all() -> None:
    import importlib

    for mod in _COMMAND_MODULES:
        importlib.import_module(mod).register(app)


_register_all()


def _one_line_warning(message, category, filename, lineno, line=None) -> str:
    # a user of the command line gets the message, not this package's file paths and source lines
    return f"warning: {message}\n"


def _one_line(text: str) -> str:
    return " ".join(text.split())


def main(argv: list[str] | None = None) -> None:
    """The console script. A malformed command line (an unknown option or command, a value of the
    wrong type, a missing argument) gives one line, `error: COMMAND: what is wrong (see 'COMMAND
    --help')`, and exit code 2, instead of the parser's usage block; `coher-kit` alone prints the
    help."""
    import sys
    import warnings

    try:  # typer >= 0.2x carries its own copy of click
        from typer._click import exceptions
    except ImportError:
        from click import exceptions

    warnings.formatwarning = _one_line_warning
    try:
        code = app(args=argv, prog_name="coher-kit", standalone_mode=False)
    except exceptions.NoArgsIsHelpError as e:
        typer.echo(e.ctx.get_help())
        sys.exit(e.exit_code)
    except exceptions.UsageError as e:
        where = e.ctx.command_path if e.ctx is not None else "coher-kit"
        typer.echo(f"error: {where}: {_one_line(e.format_message())} (see '{where} --help')", err=True)
        sys.exit(e.exit_code)
    except exceptions.ClickException as e:
        typer.echo(f"error: {_one_line(e.format_message())}", err=True)
        sys.exit(e.exit_code)
    except getattr(exceptions, "Abort", typer.Abort):
        typer.echo("error: aborted", err=True)
        sys.exit(1)
    sys.exit(code if isinstance(code, int) else 0)


if __name__ == "__main__":
    main()
