"""``cyclopt report RESULTS.json [--out DIR]``: regenerate the report and figures."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from .run import plotly_js_option


def register(app: typer.Typer) -> None:
    @app.command("report")
    def report(
        results: Path = typer.Argument(..., help="results.json written by `cyclopt run` (or `cyclopt study`)."),
        out: Optional[Path] = typer.Option(None, "--out", "-o",
                                           help="Output folder (default: the folder holding RESULTS.json)."),
        figures: bool = typer.Option(True, "--figures/--no-figures", help="Also write static PNG and SVG figures."),
        example: bool = typer.Option(False, "--example",
                                     help="Write RESULTS.json from small example computations first (a preview)."),
        plotly_js: str = plotly_js_option(),
    ) -> None:
        """Regenerate report.html (offline) and the static figures (in figures/ beside it) from RESULTS.json.

        RESULTS.json is validated first; a bad file is reported with the field that is wrong. A
        seedladder.json beside it (bench/seedladder.py) is included as the seed-ladder table.
        """
        import sys

        from ..report.schema import ResultsError, load_results, save_results

        if example:
            from ..report.example import example_results

            save_results(example_results(0), results)
        try:
            res = load_results(results)
        except ResultsError as exc:
            print(f"cyclopt report: {exc}", file=sys.stderr)
            raise typer.Exit(2) from None
        out_dir = out if out is not None else results.resolve().parent
        from ..report.seedladder import LADDER_FILE, LadderError, load_ladder

        ladder_path = results.resolve().parent / LADDER_FILE  # bench/seedladder.py writes it there
        ladder = None
        if ladder_path.is_file():
            try:
                ladder = load_ladder(ladder_path)
            except LadderError as exc:
                print(f"cyclopt report: {exc}", file=sys.stderr)
                raise typer.Exit(2) from None
        try:
            from ..report.html import write_report

            paths = []
            if figures:
                from ..report.figures import figures_dir, write_figures

                paths = write_figures(res, figures_dir(out_dir))
            html = write_report(res, out_dir, figures=paths, ladder=ladder, results_dir=results.resolve().parent,
                                plotly_js_mode=plotly_js)
        except ModuleNotFoundError as exc:
            print(f"cyclopt report: needs the optional 'report' extra ({exc.name} is not installed): "
                  "pip install 'cyclopt[report]'", file=sys.stderr)
            raise typer.Exit(2) from None
        except OSError as exc:
            print(f"cyclopt report: cannot write to {out_dir}: {exc.strerror}", file=sys.stderr)
            raise typer.Exit(2) from None
        typer.echo(f"wrote {html}")
        for p in paths:
            typer.echo(f"wrote {p}")
