"""What every `coher-kit` command shares: its error line, its exit codes, choice metavars and the
`--stage` reader.

One style for every command: an error is one line per problem, `error: coher-kit COMMAND: what is
wrong`, on stderr. Exit code 2 for a malformed command line or a bad option value (click's
convention, raised as `typer.BadParameter` and printed by `coher_kit.cli.main`), 1 for an invalid
input file or a failure.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, NoReturn

import typer
from typer.core import TyperArgument, TyperCommand

if TYPE_CHECKING:
    from coher_kit.curriculum.models import Curriculum

class _Argument(TyperArgument):
    """An argument whose help shows its metavar (FILE, RUN) without the Python type typer 0.2x
    prints beside it (`<list[Path]>`)."""

    def display_type_rich(self, ctx) -> str | None:
        return None if self.metavar is not None else super().display_type_rich(ctx)


class Command(TyperCommand):
    """A coher-kit command: its arguments' help without Python types (see _Argument)."""

    def __init__(self, *args: Any, **kwargs: Any):
        super().__init__(*args, **kwargs)
        for p in self.params:
            if type(p) is TyperArgument:
                p.__class__ = _Argument


EXIT_FAILURE = 1
EXIT_USAGE = 2
STAGE_METAVAR = "N|NAME"


def command_path() -> str:
    """'coher-kit train' inside a command, 'coher-kit' outside one."""
    from typer._click.globals import get_current_context

    ctx = get_current_context(silent=True)
    return ctx.command_path if ctx is not None and ctx.command_path else "coher-kit"


def error_lines(message: str, where: str | None = None) -> str:
    """Every line of message prefixed with `error: WHERE: ` (a curriculum error lists several)."""
    where = where or command_path()
    lines = [line for line in str(message).splitlines() if line.strip()] or ["failed"]
    return "\n".join(f"error: {where}: {line}" for line in lines)


def fail(message: str, code: int = EXIT_FAILURE) -> NoReturn:
    """Print message as error lines on stderr and leave the command with exit code `code`."""
    typer.echo(error_lines(message), err=True)
    raise typer.Exit(code)


def bad_value(option: str, message: str) -> NoReturn:
    """A bad value of `option`: one line, exit code 2 (as click reports a value of the wrong type)."""
    raise typer.BadParameter(message, param_hint=f"'{option}'")


def choices(values) -> str:
    """The metavar that shows an option's choices as click does: `[a|b|c]`."""
    return "[" + "|".join(str(v) for v in values) + "]"


def stage_option(curriculum: Curriculum, spec: str | int | None) -> int | None:
    """The 0-based index of the stage that `--stage` names by number or by name (None stays None);
    a stage the curriculum does not have is a bad value of --stage (exit 2)."""
    if spec is None:
        return None
    from coher_kit.curriculum.models import StageLookupError

    try:
        return curriculum.stage_index(spec)
    except StageLookupError as e:
        bad_value("--stage", str(e))


def examples(*lines: str) -> str:
    """A command's help epilog: an `Examples:` block kept as written (click's \\b marker)."""
    return "Examples:\n\n\b\n" + "\n".join(f"  {line}" for line in lines)
