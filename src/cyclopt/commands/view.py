"""``cyclopt view [DESIGN.json] [--task TASK | --config STUDY.toml [--case NAME]]``: the design in the browser.

Starts a local web app (Starlette + uvicorn, the ``view`` extra) on 127.0.0.1 and a free port,
prints its address and opens a browser (``--no-browser``: not). Every edit is evaluated on the
full task (docs/view.md). Exit status 2 on bad input (design, task, configuration, case,
address), before anything is served; 0 after Ctrl-C.
"""

from __future__ import annotations

from pathlib import Path
from typing import NoReturn, Optional

import typer

__all__ = ["register"]


def _fail(msg: str) -> NoReturn:
    typer.echo(f"error: {msg}", err=True)
    raise typer.Exit(2)


def register(app: typer.Typer) -> None:
    @app.command("view")
    def view_cmd(
        design_file: Optional[Path] = typer.Argument(None, help="design JSON (one instrument or bimanual, SI units); "
                                                     "default: the standard configuration fitted to the task"),
        task: Optional[Path] = typer.Option(None, "--task", help="task-space file (.npz/.csv); default: the "
                                            "study's task (--config) or the default synthetic ESD task"),
        config: Optional[Path] = typer.Option(None, "--config", help="study TOML: its task, options, design space "
                                              "and optimiser"),
        case: Optional[str] = typer.Option(None, "--case", help="the study's case: its name ('double curvature, "
                                           "70 mm') or slug (left-double-curvature-70-mm); default: from the "
                                           "design file's name when it is a run's"),
        instrument: Optional[str] = typer.Option(None, "--instrument", help="instrument of the task (one-instrument "
                                                 "design; default: the case's, else left)"),
        host: str = typer.Option("127.0.0.1", "--host", help="address to bind; a non-local one needs --allow-remote"),
        port: int = typer.Option(0, "--port", help="port (0: a free one)"),
        allow_remote: bool = typer.Option(False, "--allow-remote", help="allow binding a non-local --host (anyone "
                                          "who reaches it can save files and run optimisations)"),
        out: Path = typer.Option(Path("view-out"), "--out", help="folder for saved designs and exported parts "
                                 "(created when first written)"),
        browser: bool = typer.Option(True, "--browser/--no-browser", help="open the address in a browser"),
    ) -> None:
        """Open a design in an interactive view in the browser: the 3-D scene over the recording, editable
        fields with their bounds, live coverage, miss causes, area, binding pairs, tensions and rules, undo/redo,
        save, export and "optimise from here"."""
        try:
            import starlette  # noqa: F401
            import uvicorn  # noqa: F401
        except ImportError:
            _fail("cyclopt view needs the 'view' extra: pip install 'cyclopt[view]' (starlette, uvicorn)")
        from ..data.errors import DataFormatError
        from ..design import DesignError
        from ..study.config import ConfigError
        from ..view.app import create_app
        from ..view.open import open_session
        from ..view.server import HostError, allowed_hosts, bind, check_host, serve
        from ..workspace import TaskFrameError

        if port < 0 or port > 65535:
            _fail(f"--port {port}: expected 0 (a free port) to 65535")
        if task is not None and config is not None:
            _fail("--task and --config both name a task: give one (the study's task is its [task])")
        try:
            check_host(host, allow_remote)
        except HostError as exc:
            _fail(str(exc))
        try:
            session = open_session(design_file, task_path=task, config_path=config, case=case, instrument=instrument,
                                   out_dir=out, echo=lambda s: typer.echo(s, err=True))
        except (DesignError, DataFormatError, ConfigError, TaskFrameError) as exc:
            _fail(str(exc))
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            _fail(f"--out {out}: cannot create the folder: {exc.strerror}")
        session.state()  # the first evaluation compiles or loads the kernels before the address is printed
        try:
            sock = bind(host, port)
        except HostError as exc:
            _fail(str(exc))
        bound = sock.getsockname()[1]
        shown = f"[{host}]" if ":" in host else host
        url = f"http://{shown}:{bound}/"
        web = create_app(session, allowed_hosts=allowed_hosts(host), export_dir=out)

        def ready() -> None:
            typer.echo(f"cyclopt view: {url}  (Ctrl-C to stop)")
            if browser:
                import webbrowser

                webbrowser.open(url)

        serve(web, sock, on_ready=ready)
