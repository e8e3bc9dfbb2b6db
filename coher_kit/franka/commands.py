"""`coher-kit export-franka`, `coher-kit import-franka` and `coher-kit rehearse`."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal, Optional

import typer

from coher_kit.cliutil import STAGE_METAVAR, Command, bad_value, choices, command_path, examples, fail
from coher_kit.franka.mounting import MOUNT_HELP


def register(app: typer.Typer) -> None:
    @app.command("export-franka", epilog=examples(
        "coher-kit export-franka curricula/pick_and_place.yaml --out franka_pp",
        "coher-kit export-franka curricula/push.yaml --out franka_push --stage open_table --mount x=-0.45,yaw=2"))
    def export_franka_cmd(
        file: Annotated[Path, typer.Argument(help="curriculum YAML file", show_default=False, metavar="FILE")],
        out: Annotated[Path, typer.Option("--out", metavar="DIR", help="output folder (created if missing)")],
        stage: Annotated[
            Optional[str],
            typer.Option("--stage", metavar=STAGE_METAVAR, help="stage number (from 0, as in compile) or name; default: the last"),
        ] = None,
        mount: Annotated[Optional[str], typer.Option("--mount", metavar="x=..,y=..,z=..,yaw=..", help=MOUNT_HELP)] = None,
    ) -> None:
        """Export a stage as a real-world layout for a Franka: layout.json/csv (Franka base frame),
        a printable measurement sheet (SVG, PDF), meshes (STL, GLB) and a MoveIt planning scene."""
        from coher_kit.curriculum.problems import CurriculumError
        from coher_kit.franka._io import StageChoiceError, StageError
        from coher_kit.franka.export import export_franka
        from coher_kit.franka.mounting import MountError, parse_mount

        try:
            mounting = None if mount is None else parse_mount(mount)
        except MountError as e:
            bad_value("--mount", str(e))
        try:
            result = export_franka(file, stage, out, mounting)
        except StageChoiceError as e:
            bad_value("--stage", str(e))
        except (CurriculumError, StageError) as e:
            fail(str(e))
        except OSError as e:
            fail(f"{e.filename or out}: cannot write: {e.strerror or e}")
        for n in result.notes:
            typer.echo(f"note: {command_path()}: {n}", err=True)
        for w in result.warnings:
            typer.echo(f"warning: {command_path()}: {w}", err=True)
        src = result.layout.source
        typer.echo(f"stage {src.stage_index} '{src.stage_name}' of {file}: wrote {len(result.files)} files to {out}")
        for f in result.files:
            typer.echo(f"  {f}")

    @app.command("import-franka", epilog=examples(
        "coher-kit import-franka franka_pp/layout.json",
        "coher-kit import-franka franka_pp/layout.json --out as_built.yaml --tolerance-mm 3"))
    def import_franka_cmd(
        layout: Annotated[Path, typer.Argument(help="layout.json written by export-franka, edited after measuring",
                                               metavar="LAYOUT")],
        out: Annotated[
            Optional[Path],
            typer.Option("--out", metavar="FILE", help="curriculum YAML to write; default: <curriculum>_as_built.yaml beside it"),
        ] = None,
        tolerance_mm: Annotated[float, typer.Option(
            "--tolerance-mm", min=0.0, metavar="MM",
            help="measurement tolerance: items measured up to this far beyond the table edge or off the table "
                 "top are taken as on it (moved, with a warning)")] = 5.0,
    ) -> None:
        """Turn a measured layout.json back into a one-stage curriculum (positions relative to the
        measured table), to check the policy in simulation on the as-built scene."""
        from coher_kit.franka.export import import_franka
        from coher_kit.franka.importer import LayoutImportError

        if out is not None and out.is_dir():
            bad_value("--out", f"{out} is a directory; give the curriculum file's name (e.g. {out / 'as_built.yaml'})")
        try:
            path, warnings = import_franka(layout, out, tolerance_mm / 1000.0)
        except LayoutImportError as e:
            fail(str(e))
        except OSError as e:
            fail(f"{e.filename or out}: cannot write: {e.strerror or e}")
        for w in warnings:
            kind = "note" if w.startswith("import read ") else "warning"
            typer.echo(f"{kind}: {command_path()}: {w}", err=True)
        typer.echo(f"wrote {path}")

    @app.command("rehearse", cls=Command, epilog=examples(
        "coher-kit export-franka curricula/panda_pick_and_place.yaml --out cell",
        "coher-kit rehearse runs/panda_pp-coher-s0 cell/layout.json",
        "coher-kit rehearse runs/panda_pp-coher-s0 measured/layout.json --episodes 100 --camera-noise-mm 5 --out rehearsal.json"))
    def rehearse_cmd(
        run: Annotated[Path, typer.Argument(help="run directory written by coher-kit train", show_default=False,
                                            metavar="RUN")],
        layout: Annotated[Path, typer.Argument(help="layout.json of the cell (from export-franka, or measured)",
                                               show_default=False, metavar="LAYOUT")],
        episodes: Annotated[int, typer.Option("--episodes", min=1, metavar="K", help="tasks per condition")] = 50,
        policy: Annotated[Literal["final", "best", "latest"], typer.Option(
            "--policy", metavar=choices(("final", "best", "latest")),
            help="the last policy saved, the best-scoring one, or the latest checkpoint's (a run still going)")] = "final",
        seed: Annotated[int, typer.Option("--seed", min=0, metavar="N", help="seed of the tasks and the perturbations")] = 0,
        obstacle_error_mm: Annotated[float, typer.Option(
            "--obstacle-error-mm", min=0.0, metavar="MM", help="measurement error of each obstacle's place (std, x and y)")] = 10.0,
        camera_noise_mm: Annotated[float, typer.Option(
            "--camera-noise-mm", min=0.0, metavar="MM", help="noise of the camera's cube position (std per axis)")] = 3.0,
        camera_hz: Annotated[float, typer.Option("--camera-hz", min=0.1, metavar="HZ", help="camera frame rate")] = 30.0,
        drop_rate: Annotated[float, typer.Option(
            "--drop-rate", min=0.0, max=0.99, metavar="P", help="share of camera frames lost")] = 0.1,
        latency_steps: Annotated[int, typer.Option(
            "--latency-steps", min=0, metavar="K", help="control steps between an observation and its command")] = 1,
        predict: Annotated[bool, typer.Option(
            "--predict/--no-predict", help="show the policy the observation predicted for the step its command runs "
                                           "at (the gripper at its present velocity)")] = True,
        cells: Annotated[int, typer.Option("--cells", min=1, metavar="K",
                                           help="cells drawn with obstacle errors (the episodes go round them)")] = 5,
        held_cube: Annotated[Literal["gripper", "refit"], typer.Option(
            "--held-cube", metavar=choices(("gripper", "refit")),
            help="a grasped cube: from the gripper with the offset seen at the grasp (the paper's), or with the "
                 "offset re-measured from every camera frame (a camera that sees the cube in the hand)")] = "gripper",
        held_smoothing_ms: Annotated[float, typer.Option(
            "--held-smoothing-ms", min=0.0, metavar="MS",
            help="with --held-cube refit: time constant of the offset's average over frames (0: each frame's own)")] = 0.0,
        out: Annotated[Optional[Path], typer.Option("--out", metavar="FILE.json", help="also write the result here")] = None,
        progress: Annotated[bool, typer.Option("--progress/--no-progress", help="show a progress bar on stderr")] = True,
    ) -> None:
        """Rehearse sim-to-real: drive a trained policy through the Franka adapter in a MuJoCo cell built
        from LAYOUT, nominal and with what a real cell adds (obstacles off by their measurement error, the
        cube seen by a noisy camera that drops frames, then from the gripper once grasped (--held-cube), one step of
        latency, against which the loop predicts the gripper ahead unless --no-predict), each alone and all
        together.

        Prints one JSON line on stdout and a summary on stderr; the target is at least 90% of the nominal
        success with every perturbation."""
        import json

        from coher_kit._fs import write_atomic
        from coher_kit.franka.importer import LayoutImportError
        from coher_kit.franka.rehearsal import Perturbations, RehearsalError, rehearse_run, summary_lines
        from coher_kit.train.commands import _EpisodeBar
        from coher_kit.train.policy import PolicyError

        if not run.is_dir():
            fail(f"{run}: no such run directory")
        if out is not None and out.is_dir():
            bad_value("--out", f"{out} is a directory; give a file name ending in .json")
        try:
            p = Perturbations(obstacle_error_m=obstacle_error_mm / 1000.0, camera_noise_m=camera_noise_mm / 1000.0,
                              camera_hz=camera_hz, drop_rate=drop_rate, latency_steps=latency_steps, cells=cells,
                              held_cube=held_cube, held_smoothing_s=held_smoothing_ms / 1000.0)
            with _EpisodeBar(progress, "rehearse") as bar:
                result = rehearse_run(run, layout, episodes, policy, seed, p, progress=bar, predict_latency=predict)
            if out is not None:
                write_atomic(out, json.dumps(result, indent=2) + "\n")
        except (RehearsalError, PolicyError, LayoutImportError) as e:
            fail(str(e))
        except OSError as e:
            fail(f"{e.filename or out}: cannot write: {e.strerror or e}")
        typer.echo(json.dumps(result))
        for line in summary_lines(result):
            typer.echo(line, err=True)
