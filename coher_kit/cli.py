"""The `coher-kit` command line: thin typer commands over library functions.

Each command catches the project's errors at the boundary and prints them as `error: coher-kit
COMMAND: what is wrong` (coher_kit.cliutil). Sub-commands of heavier parts live next to their code
(`register(app)` functions) and import their dependencies inside the command body, so `coher-kit
validate` starts fast.
"""

from __future__ import annotations

import sys
from typing import Annotated, Any

import typer
from typer._click import exceptions
from typer.core import TyperCommand, TyperGroup

from coher_kit import __version__
from coher_kit.cliutil import Command


def _one_line(text: str) -> str:
    # typer 0.2x words a refused choice as pydantic does ("Value error, 'x' is not one of ...")
    return " ".join(text.replace("Value error, ", "").split())


class Group(TyperGroup):
    """The `coher-kit` group: a malformed command line (an unknown option or command, a bad value,
    a missing argument) gives one line, `error: COMMAND: what is wrong (see 'COMMAND --help')`, and
    exit code 2, under the console script and under typer's CliRunner alike; the bare command
    prints the help."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        try:
            code = super().main(args, prog_name or "coher-kit", complete_var, standalone_mode=False, **extra)
        except exceptions.NoArgsIsHelpError as e:
            typer.echo(e.ctx.get_help())
            code = e.exit_code
        except exceptions.UsageError as e:
            where = e.ctx.command_path if e.ctx is not None else "coher-kit"
            typer.echo(f"error: {where}: {_one_line(e.format_message())} (see '{where} --help')", err=True)
            code = e.exit_code
        except exceptions.ClickException as e:
            typer.echo(f"error: coher-kit: {_one_line(e.format_message())}", err=True)
            code = e.exit_code
        except typer.Abort:
            typer.echo("error: coher-kit: aborted", err=True)
            code = 1
        code = code if isinstance(code, int) else 0
        if not standalone_mode:
            return code
        sys.exit(code)


class _App(typer.Typer):
    """typer.Typer whose commands are `Command`s unless told otherwise."""

    def command(self, *args: Any, cls: type[TyperCommand] | None = None, **kwargs: Any):
        return super().command(*args, cls=cls or Command, **kwargs)


app = _App(
    name="coher-kit",
    cls=Group,
    help="Author, check, preview and train COHER environment curricula.",
    epilog="Examples:\n\n\b\n  coher-kit validate curricula/*.yaml\n  coher-kit train curricula/reach_wall.yaml\n"
           "  coher-kit COMMAND --help",
    no_args_is_help=True,
    add_completion=True,  # --install-completion / --show-completion for bash, zsh, fish, PowerShell
    rich_markup_mode=None,  # click's plain help: typer's rich panels print `<bool>` beside every flag
    pretty_exceptions_enable=False,
)


def _show_version(value: bool) -> None:
    if value:
        typer.echo(f"coher-kit {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[bool, typer.Option("--version", callback=_show_version, is_eager=True,
                                          help="Print the version and exit.")] = False,
) -> None:
    """Author, check, preview and train COHER environment curricula."""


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


def main(argv: list[str] | None = None) -> None:
    """The console script (see Group.main for how errors are printed)."""
    import warnings

    warnings.formatwarning = _one_line_warning
    app(args=argv, prog_name="coher-kit")


if __name__ == "__main__":
    main()
