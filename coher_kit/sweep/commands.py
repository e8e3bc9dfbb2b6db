"""`coher-kit sweep` and `coher-kit report`."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer


def register(app: typer.Typer) -> None:
    @app.command()
    def sweep(
        file: Annotated[Path, typer.Argument(help="curriculum YAML file", show_default=False)],
        methods: Annotated[str, typer.Option("--methods", help="comma-separated, e.g. coher,her")] = "coher,her",
        seeds: Annotated[str, typer.Option("--seeds", help="e.g. 0-19 or 0,3,7")] = "0-2",
        workers: Annotated[int, typer.Option("--workers", min=1, help="parallel local runs (default: cores)")] = None,
        out: Annotated[Path, typer.Option("--out", help="sweep directory (default runs/sweep_<curriculum>)")] = None,
        ray_address: Annotated[str, typer.Option("--ray-address", help="Ray cluster address, 'auto', or 'local'")] = None,
        gpus_per_run: Annotated[float, typer.Option("--gpus-per-run", help="with --ray-address: GPUs reserved per run "
                                                    "(0.25 = four runs share one); 0 = the runs train on CPUs")] = 0.0,
        max_episodes: Annotated[int, typer.Option("--max-episodes", min=1, help="episode budget per run")] = None,
        config: Annotated[Path, typer.Option("--config", help="train override YAML passed to every run")] = None,
        report: Annotated[bool, typer.Option("--report", help="also write the report into OUT/report")] = False,
    ) -> None:
        """Run every (method, seed); finished runs are skipped, unfinished ones resume."""
        from coher_kit.curriculum.loader import load_curriculum
        from coher_kit.curriculum.problems import CurriculumError
        from coher_kit.sweep.sweep import SweepError, parse_seeds, run_sweep
        from coher_kit.train.config import METHODS, ConfigError

        try:
            cur = load_curriculum(file)
            method_list = [m.strip() for m in methods.split(",") if m.strip()]
            bad = [m for m in method_list if m not in METHODS]
            if bad or not method_list:
                raise SweepError(f"--methods: unknown method '{bad[0] if bad else methods}' (known: {', '.join(METHODS)})")
            seed_list = parse_seeds(seeds)
            if config is not None and not config.is_file():
                raise SweepError(f"--config: {config}: no such file")
            if config is not None:  # every run would fail on it: checked once, here
                from coher_kit.train.config import build_config, load_overrides

                # each run's --method and --seed replace the file's, as they do in train
                values = {k: v for k, v in load_overrides(config).items() if k not in ("method", "seed")}
                build_config(values, str(config), max_episodes=max_episodes)
        except (CurriculumError, SweepError, ConfigError) as e:
            typer.echo(str(e), err=True)
            raise typer.Exit(1) from None
        out = out or Path("runs") / f"sweep_{cur.name}"
        if out.exists() and not out.is_dir():
            typer.echo(f"--out {out}: is a file, not a sweep directory", err=True)
            raise typer.Exit(1)
        if report and (out / "report").exists() and not (out / "report").is_dir():
            typer.echo(f"{out / 'report'}: is a file, not a report directory", err=True)
            raise typer.Exit(1)
        extra = (["--max-episodes", str(max_episodes)] if max_episodes else []) + (["--config", str(config.resolve())] if config else [])
        try:
            result = run_sweep(file.resolve(), method_list, seed_list, out, workers, ray_address, extra, echo=typer.echo,
                               gpus_per_run=gpus_per_run)
        except SweepError as e:
            typer.echo(str(e), err=True)
            raise typer.Exit(1) from None
        except KeyboardInterrupt:
            raise typer.Exit(130) from None
        typer.echo(f"sweep: results in {out}")
        if report:
            _report([out], out / "report")
        else:
            typer.echo(f"sweep: report with: coher-kit report {out} --out {out / 'report'}")
        raise typer.Exit(1 if result["failed"] else 0)

    @app.command()
    def report(
        run_dirs: Annotated[list[Path], typer.Argument(help="run or sweep directories", show_default=False)],
        out: Annotated[Path, typer.Option("--out", help="report directory")] = Path("report"),
    ) -> None:
        """Table 1 statistics (with a Wilcoxon rank-sum test) and Fig. 3/4-style plots over runs."""
        _report(run_dirs, out)


def _report(run_dirs: list[Path], out: Path) -> None:
    from coher_kit.sweep.report import build_report
    from coher_kit.sweep.runs import RunReadError
    from coher_kit.sweep.stats import describe_setting_values, median_all_text

    if out.exists() and not out.is_dir():
        typer.echo(f"--out {out}: is a file, not a report directory", err=True)
        raise typer.Exit(1)
    try:
        doc = build_report(run_dirs, out)
    except RunReadError as e:
        typer.echo(str(e), err=True)
        raise typer.Exit(1) from None
    except OSError as e:  # e.g. a report directory that cannot be created or written
        typer.echo(f"--out {out}: cannot write the report: {e.strerror or e}", err=True)
        raise typer.Exit(1) from None
    for row in doc["table1"]:
        med = "-" if row["median"] is None else f"{row['median']:.0f}"
        line = f"{row['method']}: {row['solved']}/{row['runs']} solved, median episodes {med}"
        if row["solved"] < row["runs"]:  # unsolved runs as lower bounds
            line += f" (all runs: {median_all_text(row['median_all'], row['median_all_exact'], '{:.0f}'.format)})"
        typer.echo(line)
    for method, keys in doc["setting_differences"].items():  # as the report's own warning says
        what = " | ".join(f"{k}: {describe_setting_values(vals)}" for k, vals in keys.items())
        typer.echo(f"warning: the {method} runs were not all trained with the same settings: {what}", err=True)
    for f in doc["files"]:
        typer.echo(f"wrote {f}")
