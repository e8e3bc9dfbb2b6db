"""`coher-kit sweep` and `coher-kit report`."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from coher_kit.cliutil import bad_value, choices, command_path, examples, fail
from coher_kit.train import METHODS


def register(app: typer.Typer) -> None:
    app.command(epilog=examples(
        "coher-kit sweep curricula/reach_wall.yaml --methods coher,her --seeds 0-4 --report",
        "coher-kit sweep curricula/push.yaml --seeds 0-19 --ray-address auto --gpus-per-run 0.25"))(sweep)
    app.command(epilog=examples("coher-kit report runs/sweep_push --out report_push",
                                "coher-kit report runs/push-coher-s0 runs/push-her-s0"))(report)


def _check_sweep_args(file: Path, methods: str, seeds: str, config: Path | None, recipe: str | None,
                      runtime: str | None, max_episodes: int | None, sets: list[str] | None):
    """(curriculum, methods, seeds) of a sweep, every value checked once here (each run would fail
    on it). Raises CurriculumError, SweepError, ConfigError."""
    from coher_kit.curriculum.loader import load_curriculum
    from coher_kit.sweep.sweep import SweepError, parse_seeds
    from coher_kit.train.api import compose_config
    from coher_kit.train.config import METHODS, ConfigError, load_overrides, parse_sets

    cur = load_curriculum(file)
    method_list = [m.strip() for m in methods.split(",") if m.strip()]
    bad = [m for m in method_list if m not in METHODS]
    if bad or not method_list:
        raise SweepError(f"--methods: unknown method '{bad[0] if bad else methods}' (known: {', '.join(METHODS)})")
    seed_list = parse_seeds(seeds)
    if config is not None and not config.is_file():
        raise SweepError(f"--config: {config}: no such file")
    # each run's --method and --seed replace the file's, as they do in train
    values = {k: v for k, v in load_overrides(config).items() if k not in ("method", "seed")} if config else {}
    given = parse_sets(sets)
    if {"method", "seed"} & set(given):
        raise ConfigError("--set: a sweep's methods and seeds are --methods and --seeds")
    compose_config(recipe, runtime, values, str(config or "command line"), task=cur.task, robot=cur.robot, **given,
                   max_episodes=max_episodes)
    return cur, method_list, seed_list


def _train_args(recipe: str | None, max_episodes: int | None, config: Path | None, sets: list[str] | None) -> list[str]:
    """The `coher-kit train` arguments every run gets (the runtime profile is added per new run)."""
    return ((["--recipe", recipe] if recipe else []) + (["--max-episodes", str(max_episodes)] if max_episodes else [])
            + (["--config", str(config.resolve())] if config else []) + [a for kv in sets or [] for a in ("--set", kv)])


def sweep(
    file: Annotated[Path, typer.Argument(help="curriculum YAML file", show_default=False, metavar="FILE")],
    methods: Annotated[str, typer.Option("--methods", metavar="M,M...",
                                         help=f"comma-separated methods from {choices(METHODS)}")] = "coher,her",
    seeds: Annotated[str, typer.Option("--seeds", metavar="SEEDS", help="e.g. 0-19 or 0,3,7")] = "0-2",
    recipe: Annotated[str | None, typer.Option("--recipe", metavar="NAME", help="fast (default) or paper, for every run; see coher-kit recipes")] = None,
    workers: Annotated[int | None, typer.Option("--workers", min=1, metavar="N", help="parallel local runs (default: cores)")] = None,
    out: Annotated[Path | None, typer.Option("--out", metavar="DIR", help="sweep directory (default runs/sweep_<curriculum>)")] = None,
    ray_address: Annotated[str | None, typer.Option("--ray-address", metavar="ADDR",
                                                    help="Ray cluster address (host:port, ray://host:port), 'auto', or 'local'")] = None,
    gpus_per_run: Annotated[float, typer.Option("--gpus-per-run", metavar="G", help="with --ray-address: GPUs reserved per run "
                                                "(0.25 = four runs share one); 0 = the runs train on CPUs")] = 0.0,
    max_episodes: Annotated[int | None, typer.Option("--max-episodes", min=1, metavar="N", help="episode budget per run")] = None,
    config: Annotated[Path | None, typer.Option("--config", metavar="FILE", help="train override YAML passed to every run")] = None,
    runtime: Annotated[str | None, typer.Option("--runtime", metavar="NAME", help="runtime profile of new runs: auto (default: one-core "
                                                "when each run has one core), standard or one-core")] = None,
    sets: Annotated[list[str] | None, typer.Option("--set", metavar="KEY=VALUE", help="config value for every run, over --config "
                                                   "(repeatable)")] = None,
    report: Annotated[bool, typer.Option("--report", help="also write the report into OUT/report")] = False,
) -> None:
    """Run every (method, seed); finished runs are skipped, unfinished ones resume with their recorded config.

    One sweep at a time writes a sweep directory: a second one is refused (exit 1)."""
    from coher_kit.curriculum.problems import CurriculumError
    from coher_kit.sweep.sweep import SweepError, parse_seeds, run_sweep
    from coher_kit.train.commands import _check_recipe_and_runtime
    from coher_kit.train.config import ConfigError

    _check_recipe_and_runtime(recipe, runtime)
    method_list = [m.strip() for m in methods.split(",") if m.strip()]
    bad = [m for m in method_list if m not in METHODS]
    if bad or not method_list:
        bad_value("--methods", f"unknown method '{bad[0] if bad else methods}' (known: {', '.join(METHODS)})")
    try:
        parse_seeds(seeds)
    except SweepError as e:
        bad_value("--seeds", str(e))
    try:
        cur, method_list, seed_list = _check_sweep_args(file, methods, seeds, config, recipe, runtime, max_episodes,
                                                            sets)
    except (CurriculumError, SweepError, ConfigError) as e:
        fail(str(e))
    out = out or Path("runs") / f"sweep_{cur.name}"
    if out.exists() and not out.is_dir():
        fail(f"--out {out}: is a file, not a sweep directory")
    if report and (out / "report").exists() and not (out / "report").is_dir():
        fail(f"{out / 'report'}: is a file, not a report directory")
    try:
        result = run_sweep(file.resolve(), method_list, seed_list, out, workers, ray_address,
                           _train_args(recipe, max_episodes, config, sets), echo=typer.echo, gpus_per_run=gpus_per_run,
                           runtime=None if runtime in (None, "auto") else runtime)
    except SweepError as e:
        fail(str(e))
    except KeyboardInterrupt:
        raise typer.Exit(130) from None
    typer.echo(f"sweep: results in {out}")
    if report:
        _report([out], out / "report")
    else:
        typer.echo(f"sweep: report with: coher-kit report {out} --out {out / 'report'}")
    raise typer.Exit(1 if result["failed"] else 0)


def report(
    run_dirs: Annotated[list[Path], typer.Argument(help="run or sweep directories", show_default=False, metavar="RUN")],
    out: Annotated[Path, typer.Option("--out", metavar="DIR", help="report directory")] = Path("report"),
) -> None:
    """Table 1 statistics (with a Wilcoxon rank-sum test) and Fig. 3/4-style plots over runs."""
    _report(run_dirs, out)


def _report(run_dirs: list[Path], out: Path) -> None:
    from coher_kit.sweep.report import build_report
    from coher_kit.sweep.runs import RunReadError
    from coher_kit.sweep.stats import describe_setting_values, median_all_text

    if out.exists() and not out.is_dir():
        fail(f"--out {out}: is a file, not a report directory")
    try:
        doc = build_report(run_dirs, out)
    except RunReadError as e:
        fail(str(e))
    except OSError as e:  # e.g. a report directory that cannot be created or written
        fail(f"--out {out}: cannot write the report: {e.strerror or e}")
    for row in doc["table1"]:
        med = "-" if row["median"] is None else f"{row['median']:.0f}"
        line = f"{row['method']}: {row['solved']}/{row['runs']} solved, median episodes {med}"
        if row["solved"] < row["runs"]:  # unsolved runs as lower bounds
            line += f" (all runs: {median_all_text(row['median_all'], row['median_all_exact'], '{:.0f}'.format)})"
        typer.echo(line)
    for w in doc["warnings"]:
        typer.echo(f"warning: {command_path()}: {w}", err=True)
    for method, keys in doc["setting_differences"].items():  # as the report's own warning says
        what = " | ".join(f"{k}: {describe_setting_values(vals)}" for k, vals in keys.items())
        typer.echo(f"warning: the {method} runs were not all trained with the same settings: {what}", err=True)
    for f in doc["files"]:
        typer.echo(f"wrote {f}")
