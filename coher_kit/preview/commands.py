"""`coher-kit preview`: every stage in the browser (viser), or as a static page / thumbnails."""

from __future__ import annotations

import logging
import signal
import threading
from pathlib import Path
from typing import Annotated

import typer


def register(app: typer.Typer) -> None:
    @app.command("preview")
    def preview(
        file: Annotated[Path, typer.Argument(help="curriculum YAML file", show_default=False)],
        host: Annotated[str, typer.Option("--host", help="interface to bind; 0.0.0.0 exposes the viewer to the network")] = "127.0.0.1",
        port: Annotated[int, typer.Option("--port", help="port to try first (the next free one is used when busy)")] = 8080,
        stage: Annotated[int | None, typer.Option("--stage", help="stage shown first (with --html/--png: the only one written)")] = None,
        html: Annotated[Path | None, typer.Option("--html", help="write a self-contained HTML page of all stages and exit")] = None,
        png: Annotated[Path | None, typer.Option("--png", help="write a PNG thumbnail per stage into this directory and exit")] = None,
        policy: Annotated[Path | None, typer.Option("--policy", help="training run whose policy plays the rollouts (default: random)")] = None,
    ) -> None:
        """Show every stage of a curriculum in the browser; reloads when the file changes."""
        from coher_kit.curriculum.loader import load_curriculum
        from coher_kit.curriculum.problems import CurriculumError
        from coher_kit.preview.policy import PolicyError
        from coher_kit.preview.server import PreviewError
        from coher_kit.sim.compiler import CompileError, check_stage_index
        from coher_kit.curriculum.sampling import SamplingError

        try:
            if html is not None or png is not None:
                from coher_kit.preview import static

                if policy is not None:
                    raise PreviewError("--policy: rollouts play in the live viewer only; --html and --png show the "
                                       "stages without a policy (leave out --policy, or --html/--png)")
                if html is not None and html.is_dir():
                    raise PreviewError(f"--html {html}: is a directory; give the page's file name (e.g. {html / 'preview.html'})")

                cur = load_curriculum(file)
                if stage is not None:
                    check_stage_index(cur, stage)  # before any file is written
                if html is not None:
                    typer.echo(f"wrote {static.write_html(cur, html, stage)}")
                if png is not None:
                    for path in static.write_pngs(cur, png, stage):
                        typer.echo(f"wrote {path}")
                return
            _serve(file, host, port, stage, policy)
        except (CurriculumError, CompileError, PolicyError, PreviewError, SamplingError) as e:
            typer.echo(f"{file}: {e}" if isinstance(e, CompileError) else str(e), err=True)
            raise typer.Exit(1) from None
        except OSError as e:
            where = e.filename or f"{host}:{port}"
            typer.echo(f"{where}: {e.strerror or e}", err=True)
            raise typer.Exit(1) from None


def _serve(file: Path, host: str, port: int, stage: int | None, policy_run: Path | None) -> None:
    from coher_kit.preview.policy import load_policy
    from coher_kit.preview.server import PreviewServer

    # A client that connects and hangs up without a request (a port check, a scanner) makes the
    # websockets library log a full traceback; that is noise on the author's terminal.
    logging.getLogger("websockets.server").setLevel(logging.CRITICAL)
    policy = load_policy(policy_run) if policy_run is not None else None
    server = PreviewServer(file, host=host, port=port, stage=stage, policy=policy)
    stop = threading.Event()
    # Ctrl-C and SIGTERM (a service manager, a test harness) both stop cleanly; handling SIGINT
    # explicitly also works where a shell started us with SIGINT ignored (background jobs).
    previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
    typer.echo(f"coher-kit preview: {server.url}  (Ctrl-C to stop)", color=False)
    try:
        while not stop.wait(0.2):
            pass
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        server.stop()
    typer.echo("coher-kit preview: stopped")
