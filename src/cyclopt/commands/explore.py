"""``cyclopt explore CONFIG.toml``: what it takes to reach the target share of the task.

Per case, each lever of the configuration (more tendons, a free scaffold
radius, the tool-length range, per-tendon feeding, the clearance rule) is
optimised with the case study's pipeline at the configuration's budget, next
to the unchanged problem at the same budget (:mod:`cyclopt.study.explore`).
Prints a table per case and the answer line; ``--out`` writes ``explore.json``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer
from .. import _json as strict_json

__all__ = ["register"]


def register(app: typer.Typer) -> None:
    @app.command("explore")
    def explore_cmd(
        config: Path = typer.Argument(..., help="explore TOML (levers, cases, target_pct, evals)"),
        out: Optional[Path] = typer.Option(None, "--out", help="folder for explore.json"),
        evals: Optional[int] = typer.Option(None, "--evals", help="override evaluations per lever"),
        cases: Optional[list[str]] = typer.Option(None, "--case", help="override the cases: a case key "
                                                  "'instrument/case name' (repeat for several)"),
        as_json: bool = typer.Option(False, "--json", help="print the result as JSON"),
    ) -> None:
        """What it takes to reach the target share of the task, per case: the
        smallest lever found (or the best within the limits)."""
        from .._atomic import atomic_write_text
        from ..data.errors import DataFormatError
        from ..study.config import ConfigError
        from ..workspace.coverage import TaskFrameError
        from ..study.explore import format_explore, load_explore_config, run_explore

        try:
            ecfg = load_explore_config(config, evals=evals, cases=cases)
            result = run_explore(ecfg, echo=(lambda s: None) if as_json else None)
        except (ConfigError, DataFormatError, TaskFrameError) as exc:
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(2) from None
        if out is not None:
            out.mkdir(parents=True, exist_ok=True)
            atomic_write_text(out / "explore.json", strict_json.dumps(result, indent=1) + "\n")
        typer.echo(strict_json.dumps(result, indent=1) if as_json else format_explore(result))
