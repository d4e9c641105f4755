"""``cyclopt run``: the main job (baseline comparison + ESD case study) → out/."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

#: The help of the flags that keep more than the results in out/ (run, optimise, study).
KEEP_CHECKPOINTS = ("keep out/checkpoints/ after the run finishes (removed by default once results.json and the "
                    "report are written; an interrupted run always keeps them for --resume)")
KEEP_RECORDING = ("keep the synthetic recording (Motive + ATI files) in out/recording/; by default it is not kept, "
                  "as `cyclopt synth` regenerates it from its seed (run.json and results.json say how)")
PRETTY_RESULTS = "also write results.pretty.json: the results indented, every array inline (results.json is compact)"


def plotly_js_option():
    """``--plotly-js inline|file`` (shared by ``run``, ``optimise`` and ``report``)."""
    from ..report.page import PLOTLY_JS_MODES

    def check(value: str) -> str:
        if value not in PLOTLY_JS_MODES:
            raise typer.BadParameter(f"must be one of {', '.join(PLOTLY_JS_MODES)}, got {value!r}")
        return value

    return typer.Option("inline", "--plotly-js", callback=check,
                        help="plotly.js inside report.html (inline: one file travels) or in plotly.min.js beside it "
                             "(file)")


def execute(verb: str, settled, out: Path, *, resume: bool, force: bool, report: bool = True, keep=None,
            plotly_js: str = "inline") -> None:
    """Shared by ``run`` and ``optimise``: run the study, print the tables, map errors to exit codes.
    ``keep``: :class:`cyclopt.study.outdir.Keep` (what out/ keeps beyond the results)."""
    from ..report.text import format_tables
    from ..study.casestudy import run_study
    from ._errors import study_errors

    with study_errors(settled.hint):
        results = settled.results(out, resume=resume, noun="run", run=lambda: run_study(
            settled.cfg, out, resume=resume, force=force, executor_spec=settled.dask, report=report,
            plotly_js=plotly_js, resume_hint=settled.hint, manifest=settled.manifest(verb), keep=keep))
    typer.echo("")
    if results.meta.breakdown:
        from ..problem.timing import format_breakdown

        typer.echo(format_breakdown(results.meta.breakdown) + "\n")
    typer.echo(format_tables(results))
    typer.echo(f"\nwrote {out / 'results.json'}" + (f", {out / 'report.html'}" if report else ""))


def register(app: typer.Typer) -> None:
    @app.command("run")
    def run(
        quick: Optional[bool] = typer.Option(None, "--quick/--full", help="the CI-sized budget (about two minutes) "
                                             "or the full one (default; with --resume: as the run was started)"),
        config: Path = typer.Option(None, "--config", help="study TOML; keys it lacks come from the preset"),
        out: Path = typer.Option(Path("out"), "--out", help="output folder"),
        resume: bool = typer.Option(False, "--resume", help="continue an interrupted run from its checkpoints, "
                                    "with the configuration it was started with (out/config.resolved.toml)"),
        force: bool = typer.Option(False, "--force", help="replace the results already in --out"),
        dask: str = typer.Option(None, "--dask", help="evaluate on Dask: 'local:N' or 'tcp://scheduler:8786'"),
        report: bool = typer.Option(True, "--report/--no-report", help="write report.html and figures"),
        plotly_js: str = plotly_js_option(),
        export_violations: bool = typer.Option(False, "--export-violations",
                                               help="also write the parts of designs that break a printing rule "
                                               "(by default only parts that can be made are written)"),
        keep_checkpoints: bool = typer.Option(False, "--keep-checkpoints", help=KEEP_CHECKPOINTS),
        keep_recording: bool = typer.Option(False, "--keep-recording", help=KEEP_RECORDING),
        pretty_results: bool = typer.Option(False, "--pretty-results", help=PRETTY_RESULTS),
    ) -> None:
        """Run the seed's baseline comparison and the ESD case study on the embedded
        synthetic recording; print Tables I and II; write out/ (report.html,
        results.json, designs, figures)."""
        from ..study.config import CASE_STUDY
        from ..study.outdir import Keep
        from ._errors import study_errors
        from ._resume import settle

        preset = None if quick is None else ("quick" if quick else "full")
        with study_errors(f"cyclopt run --resume --out {out}"):
            settled = settle("run", out, resume=resume, preset=preset, config=config, dask=dask,
                             default_preset="full", build=CASE_STUDY.from_preset, load_resolved=CASE_STUDY.load)
        if export_violations:
            import dataclasses

            settled = dataclasses.replace(settled, cfg=settled.cfg.model_copy(update={"export_violations": True}))
        execute("run", settled, out, resume=resume, force=force, report=report, plotly_js=plotly_js,
                keep=Keep(checkpoints=keep_checkpoints, recording=keep_recording, pretty_results=pretty_results))
