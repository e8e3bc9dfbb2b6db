"""`coher-kit fork`, `coher-kit analyze stages` and `coher-kit analyze contacts`."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Optional

import typer

from coher_kit.cliutil import Command, examples, fail

analyze_app = typer.Typer(help="Read finished or unfinished runs: episodes per stage, push contacts.",
                          no_args_is_help=True, rich_markup_mode=None)


def _fail(e: Exception) -> None:
    fail(str(e), getattr(e, "exit_code", 1))


def _report(make, summary, out: Path | None) -> None:
    """Make the document (a failure is one line and its exit code), write it to `out` atomically
    when given, then print its summary lines."""
    from coher_kit._fs import write_atomic
    from coher_kit.analysis import AnalysisError

    try:
        doc = make()
        if out is not None:
            out.parent.mkdir(parents=True, exist_ok=True)
            write_atomic(out, json.dumps(doc, indent=2) + "\n")
    except (AnalysisError, OSError) as e:
        _fail(e)
    for line in summary(doc):
        typer.echo(line)
    if out is not None:
        typer.echo(f"wrote {out}")


@analyze_app.command("stages", cls=Command, epilog=examples(
    "coher-kit analyze stages runs/push_paper",
    "coher-kit analyze stages runs/push-coher-s0 runs/push-coher-s1 --out stages.json"))
def stages(
    paths: Annotated[list[Path], typer.Argument(help="run or sweep directories, or results files of "
                                                "benchmarks/bench_sample_efficiency.py", show_default=False,
                                                metavar="PATH")],
    out: Annotated[Optional[Path], typer.Option("--out", metavar="FILE.json",
                                                help="also write the statistics as JSON here")] = None,
) -> None:
    """Training episodes per stage of runs through the stages, beside the paper's per-stage means."""
    from coher_kit.analysis.stages import stage_breakdown, summary_lines

    _report(lambda: stage_breakdown(paths), summary_lines, out)


@analyze_app.command("contacts", cls=Command, epilog=examples(
    "coher-kit analyze contacts runs/push-coher-s0",
    "coher-kit analyze contacts runs/push-coher-s0 --window 250 --checkpoint ckpt_000003000 --out contacts.json"))
def contacts_(
    runs: Annotated[list[Path], typer.Argument(help="push run directories", show_default=False, metavar="RUN")],
    window: Annotated[int, typer.Option("--window", min=1, metavar="K", help="episodes per window")] = 500,
    checkpoint: Annotated[Optional[str], typer.Option("--checkpoint", metavar="NAME", help="checkpoint folder name, "
                                                      "e.g. ckpt_000003000 (default: the latest)")] = None,
    out: Annotated[Optional[Path], typer.Option("--out", metavar="FILE.json",
                                                help="also write the windows as JSON here")] = None,
) -> None:
    """What a push run's training episodes did to the cube, per window: moved, toward the goal,
    off the table, the gripper behind it."""
    from coher_kit.analysis.contacts import contacts, summary_lines

    _report(lambda: contacts(runs, window, checkpoint), summary_lines, out)


def register(app: typer.Typer) -> None:
    @app.command("fork", cls=Command, epilog=examples(
        "coher-kit fork runs/push-coher-s1 runs/fork --checkpoint ckpt_000010350 --set current_stage_share=0.5",
        "coher-kit train curricula/push.yaml --run-dir runs/fork --resume"))
    def fork_(
        src: Annotated[Path, typer.Argument(help="the run directory to fork (only read)", show_default=False,
                                            metavar="RUN")],
        dest: Annotated[Path, typer.Argument(help="the new run directory (absent or empty)", show_default=False,
                                             metavar="DEST")],
        checkpoint: Annotated[str, typer.Option("--checkpoint", metavar="NAME",
                                                help="checkpoint to start from, e.g. ckpt_000010350",
                                                show_default=False)],
        sets: Annotated[list[str], typer.Option("--set", metavar="KEY=VALUE", help="a changed setting (the value "
                                                "is read as YAML); repeat for several", show_default=False)],
    ) -> None:
        """Copy a run at one of its checkpoints with changed settings, to continue with `train --resume`."""
        from coher_kit.analysis import AnalysisError
        from coher_kit.analysis.fork import fork, parse_sets

        try:
            ev = fork(src, dest, checkpoint, parse_sets(sets))
        except (AnalysisError, OSError) as e:
            _fail(e)
        changed = ", ".join(f"{k} {a!r} -> {b!r}" for k, (a, b) in ev["changed"].items()) or "no setting changed"
        typer.echo(f"{dest} starts at episode {ev['episodes']} of {src} with {changed}; "
                   f"continue it with: coher-kit train CURRICULUM --run-dir {dest} --resume")

    app.add_typer(analyze_app, name="analyze")
