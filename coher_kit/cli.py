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
    "coher_kit.franka.commands",
)


def _register_all() -> None:
    import importlib

    for mod in _COMMAND_MODULES:
        importlib.import_module(mod).register(app)


_register_all()


def _one_line_warning(message, category, filename, lineno, line=None) -> str:
    # a user of the command line gets the message, not this package's file paths and source lines
    return f"warning: {message}\n"


def main() -> None:
    import warnings

    warnings.formatwarning = _one_line_warning
    app()


if __name__ == "__main__":
    main()
