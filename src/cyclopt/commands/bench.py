"""``cyclopt bench NAME``: run one of the benchmarks in the source checkout's bench/."""

from __future__ import annotations

import runpy
import sys
from pathlib import Path

import typer

BENCHMARKS = ("kernel", "workspace", "objective", "optimisers", "scale", "bimanual", "export", "areas", "baseline", "starts",
              "bestknown", "misses", "view")


def _bench_dir() -> Path:
    # Benchmarks live next to the package in a source checkout (src/cyclopt → ../../bench).
    return Path(__file__).resolve().parents[3] / "bench"


def register(app: typer.Typer) -> None:
    @app.command("bench", context_settings={"allow_extra_args": True, "ignore_unknown_options": True})
    def bench(
        ctx: typer.Context,
        name: str = typer.Argument(..., help=f"one of: {', '.join(BENCHMARKS)}"),
    ) -> None:
        """Run a benchmark from bench/ (ours vs the obvious method, side by side).

        Extra arguments are passed to the benchmark script, e.g.
        ``cyclopt bench optimisers --seeds 3``.
        """
        if name not in BENCHMARKS:
            typer.echo(f"error: unknown benchmark {name!r}; choose one of {', '.join(BENCHMARKS)}", err=True)
            raise typer.Exit(2)
        script = _bench_dir() / f"{name}.py"
        if not script.is_file():
            typer.echo(f"error: {script} not found: benchmarks run from a source checkout of cyclopt", err=True)
            raise typer.Exit(2)
        sys.argv = [str(script), *ctx.args]
        runpy.run_path(str(script), run_name="__main__")
