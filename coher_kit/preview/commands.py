"""`coher-kit preview`: every stage in the browser (viser), or as a static page / thumbnails."""

from __future__ import annotations

import logging
import signal
import threading
from pathlib import Path
from typing import Annotated

import typer

from coher_kit.cliutil import STAGE_METAVAR, bad_value, command_path, examples, fail, stage_option


DEPRECATED_POLICY = "--policy RUN is now --run RUN (evaluate's --policy picks final or best); the old name will go"


def register(app: typer.Typer) -> None:
    @app.command("preview", epilog=examples(
        "coher-kit preview curricula/push.yaml",
        "coher-kit preview curricula/push.yaml --stage open_table --run runs/push-coher-s0",
        "coher-kit preview curricula/push.yaml --html push.html --png thumbs/"))
    def preview(
        file: Annotated[Path, typer.Argument(help="curriculum YAML file", show_default=False, metavar="FILE")],
        host: Annotated[str, typer.Option("--host", metavar="HOST", help="interface to bind; 0.0.0.0 exposes the viewer to the network")] = "127.0.0.1",
        port: Annotated[int, typer.Option("--port", min=1, max=65535, metavar="PORT", help="port to try first (the next free one is used when busy)")] = 8080,
        stage: Annotated[str | None, typer.Option("--stage", metavar=STAGE_METAVAR, help="stage shown first, by number (from 0) or name (with --html/--png: the only one written)")] = None,
        html: Annotated[Path | None, typer.Option("--html", metavar="FILE", help="write a self-contained HTML page of all stages and exit")] = None,
        png: Annotated[Path | None, typer.Option("--png", metavar="DIR", help="write a PNG thumbnail per stage into this directory and exit")] = None,
        run: Annotated[Path | None, typer.Option("--run", metavar="RUN", help="training run directory whose policy plays the rollouts (default: random actions)")] = None,
        policy: Annotated[Path | None, typer.Option("--policy", hidden=True, metavar="RUN", help="old name of --run")] = None,
    ) -> None:
        """Show every stage of a curriculum in the browser; reloads when the file changes."""
        from coher_kit.curriculum.loader import load_curriculum
        from coher_kit.curriculum.problems import CurriculumError
        from coher_kit.preview.policy import PolicyError
        from coher_kit.preview.server import PreviewError
        from coher_kit.curriculum.sampling import SamplingError
        from coher_kit.sim.compiler import CompileError

        if policy is not None:
            if run is not None:
                bad_value("--policy", "give --run only (--policy is its old name)")
            typer.echo(f"warning: {command_path()}: {DEPRECATED_POLICY}", err=True)
            run = policy
        try:
            cur = load_curriculum(file)
            index = stage_option(cur, stage)  # before any file is written or a port bound
            if html is not None or png is not None:
                from coher_kit.preview import static

                if run is not None:
                    bad_value("--run", "rollouts play in the live viewer only; --html and --png show the stages "
                                       "without a policy (leave out --run, or --html/--png)")
                if html is not None and html.is_dir():
                    bad_value("--html", f"{html} is a directory; give the page's file name (e.g. {html / 'preview.html'})")
                if html is not None:
                    typer.echo(f"wrote {static.write_html(cur, html, index)}")
                if png is not None:
                    for path in static.write_pngs(cur, png, index):
                        typer.echo(f"wrote {path}")
                return
            _serve(file, host, port, index, run)
        except PolicyError as e:
            fail(f"--run {e}")
        except (CurriculumError, PreviewError, SamplingError) as e:
            fail(str(e))
        except CompileError as e:
            fail(f"{file}: {e}")
        except OSError as e:
            fail(f"{e.filename or f'{host}:{port}'}: {e.strerror or e}")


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
