"""``cyclopt study [CONFIG.toml]``: the many-recording study (cohort, aggregations, leave-one-out)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from .run import KEEP_CHECKPOINTS, PRETTY_RESULTS


def register(app: typer.Typer) -> None:
    @app.command("study")
    def study(
        config: Path = typer.Argument(None, help="study TOML ([cohort], cases, instruments, budget); keys it lacks "
                                                 "come from the preset; none: the preset itself"),
        quick: Optional[bool] = typer.Option(None, "--quick/--full", help="the CI-sized preset (study-quick) instead "
                                             "of 'study'; with --resume: as the study was started"),
        out: Path = typer.Option(Path("out-study"), "--out", help="output folder"),
        resume: bool = typer.Option(False, "--resume", help="continue an interrupted study: finished folds are kept"),
        force: bool = typer.Option(False, "--force", help="replace the results already in --out"),
        dask: str = typer.Option(None, "--dask", help="run the optimisations on Dask: 'local:N' or "
                                                      "'tcp://scheduler:8786' (checkpoints on a shared file system)"),
        report: bool = typer.Option(True, "--report/--no-report", help="write report.html and figures"),
        keep_checkpoints: bool = typer.Option(False, "--keep-checkpoints", help=KEEP_CHECKPOINTS),
        pretty_results: bool = typer.Option(False, "--pretty-results", help=PRETTY_RESULTS),
    ) -> None:
        """Optimise designs to a cohort of SYNTHETIC recordings (surgeons × repeats) with each
        aggregation (pooled, worst, mean-floor), next to the standard configuration, and
        validate them leave-one-recording-out. Prints in-sample and held-out coverage; writes
        results.json (its study section), report.html, the designs and the resolved
        configuration. Ctrl-C stops cleanly; --resume continues."""
        from ..study.cohort import COHORT_STUDY, format_study_tables, run_cohort_study
        from ..study.outdir import Keep
        from ._errors import study_errors
        from ._resume import settle

        preset = None if quick is None else ("study-quick" if quick else "study")
        with study_errors(f"cyclopt study --resume --out {out}"):
            settled = settle("study", out, resume=resume, preset=preset, config=config, dask=dask,
                             default_preset="study", build=COHORT_STUDY.from_preset, load_resolved=COHORT_STUDY.load)
        with study_errors(settled.hint):
            results = settled.results(out, resume=resume, noun="study", run=lambda: run_cohort_study(
                settled.cfg, out, resume=resume, force=force, dask=settled.dask, report=report,
                resume_hint=settled.hint, manifest=settled.manifest("study"),
                keep=Keep(checkpoints=keep_checkpoints, pretty_results=pretty_results)))
        typer.echo("")
        typer.echo(format_study_tables(results))
        typer.echo(f"wrote {out / 'results.json'}" + (f", {out / 'report.html'}" if report else ""))
