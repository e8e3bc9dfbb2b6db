"""`coher-kit results collect|table`: per-seed records that outlive the run directories, and the
Table 1 report made from them (see coher_kit/sweep/table1.py)."""

from __future__ import annotations

import datetime
from pathlib import Path
from typing import Annotated

import typer

from coher_kit.cliutil import Command, examples, fail


def register(app: typer.Typer) -> None:
    results = typer.Typer(help="Per-seed result records (committed) and the Table 1 made from them.",
                          no_args_is_help=True, rich_markup_mode=None)
    app.add_typer(results, name="results")

    @results.command(cls=Command, epilog=examples(
        "coher-kit results collect runs/table1_pnp_paper --recipe paper --cap 100000 --into docs/results/table1_runs.json"))
    def collect(
        run_dirs: Annotated[list[Path], typer.Argument(help="run or sweep directories", show_default=False, metavar="RUN")],
        into: Annotated[Path, typer.Option("--into", metavar="FILE", help="records file (JSON), created if missing")],
        recipe: Annotated[str | None, typer.Option("--recipe", metavar="NAME", help="the recipe the runs trained with, "
                                                   "where the run does not record it")] = None,
        cap: Annotated[int | None, typer.Option("--cap", min=1, metavar="N", help="the declared episode cap of these runs")] = None,
    ) -> None:
        """Add or update the records of runs; a record only moves forward (more episodes or finished)."""
        from coher_kit.sweep.runs import RunReadError
        from coher_kit.sweep.table1 import RecordsError, collect as collect_runs

        try:
            changes = collect_runs(run_dirs, into, recipe, cap, datetime.date.today().isoformat())
        except (RecordsError, RunReadError) as e:
            fail(str(e))
        for line in changes:
            typer.echo(line)
        typer.echo(f"results: {len(changes)} record(s) changed in {into}")

    @results.command(cls=Command, epilog=examples("coher-kit results table docs/results/table1_runs.json --out docs/results"))
    def table(
        records: Annotated[Path, typer.Argument(help="records file (JSON)", show_default=False, metavar="RECORDS")],
        out: Annotated[Path, typer.Option("--out", metavar="DIR", help="output directory")] = Path("report"),
    ) -> None:
        """Table 1 (Markdown and JSON) with Kaplan-Meier medians and COHER-vs-HER tests, and figures."""
        from coher_kit.sweep.table1 import RecordsError, write_table

        try:
            paths = write_table(records, out)
        except RecordsError as e:
            fail(str(e))
        typer.echo((out / "table1.md").read_text(), nl=False)
        typer.echo(f"results: wrote {len(paths)} files into {out}")

    @results.command(cls=Command, epilog=examples(
        "coher-kit results compare docs/results/table1_runs.json docs/results/generated_curricula_runs.json \\",
        "    --baseline H=pick_and_place/fast/coher --arm G-add=pick_and_place_final_add/fast/coher \\",
        "    --arm C=pick_and_place_final/fast/coher --seeds 10-14 --out docs/results --name generated_pick_and_place"))
    def compare(
        records: Annotated[list[Path], typer.Argument(help="records files (JSON)", show_default=False, metavar="RECORDS")],
        baseline: Annotated[str, typer.Option("--baseline", metavar="[LABEL=]TASK/RECIPE/METHOD",
                                              help="the cell the arms are tested against")],
        arm: Annotated[list[str], typer.Option("--arm", metavar="[LABEL=]TASK/RECIPE/METHOD",
                                               help="a cell to test against the baseline (repeatable)")],
        seeds: Annotated[str | None, typer.Option("--seeds", metavar="LIST",
                                                  help="only these seeds of every cell, e.g. 10-14")] = None,
        out: Annotated[Path, typer.Option("--out", metavar="DIR", help="output directory")] = Path("report"),
        name: Annotated[str, typer.Option("--name", metavar="NAME", help="output files NAME.md, NAME.json")] = "compare",
    ) -> None:
        """Arms against a baseline: medians, Kaplan-Meier medians, one-sided rank-sum and log-rank
        p-values, each family Holm-adjusted over the arms."""
        from coher_kit.cliutil import EXIT_USAGE, bad_value
        from coher_kit.sweep.compare import ArmError, parse_arm, write_compare
        from coher_kit.sweep.sweep import SweepError, parse_seeds
        from coher_kit.sweep.table1 import RecordsError

        if not name or "/" in name or name.startswith(".") or name.endswith((".md", ".json")):
            bad_value("--name", f"'{name}' is not a file name without its suffix (no '/', not starting with '.', "
                                "no .md or .json: both files are written)")
        try:
            chosen = parse_seeds(seeds) if seeds is not None else None
        except SweepError as e:
            bad_value("--seeds", str(e).removeprefix("--seeds: "))
        try:
            spec = parse_arm(baseline, "--baseline")
            arms = [parse_arm(a, "--arm") for a in arm]
            paths, text = write_compare(records, spec, arms, chosen, out, name)
        except ArmError as e:
            fail(str(e), EXIT_USAGE)
        except RecordsError as e:
            fail(str(e))
        typer.echo(text, nl=False)
        typer.echo(f"results: wrote {len(paths)} files into {out}")
