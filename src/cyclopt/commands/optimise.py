"""``cyclopt optimise CONFIG.toml``: run the study a configuration describes."""

from __future__ import annotations

from pathlib import Path

import typer

from .run import KEEP_CHECKPOINTS, KEEP_RECORDING, PRETTY_RESULTS, plotly_js_option


def register(app: typer.Typer) -> None:
    @app.command("optimise")
    def optimise(
        config: Path = typer.Argument(..., help="study TOML (task-space source, cases, loads, budget, seeds)"),
        out: Path = typer.Option(Path("out"), "--out", help="output folder"),
        preset: str = typer.Option(None, "--preset", help="preset that fills keys the file lacks: full (default) "
                                   "or quick (none for a resolved file, resolved = true); with --resume: as the run "
                                   "was started"),
        resume: bool = typer.Option(False, "--resume", help="continue an interrupted run from its checkpoints"),
        force: bool = typer.Option(False, "--force", help="replace the results already in --out"),
        dask: str = typer.Option(None, "--dask", help="evaluate on Dask: 'local:N' or 'tcp://scheduler:8786'"),
        report: bool = typer.Option(True, "--report/--no-report", help="write report.html and figures"),
        keep_checkpoints: bool = typer.Option(False, "--keep-checkpoints", help=KEEP_CHECKPOINTS),
        keep_recording: bool = typer.Option(False, "--keep-recording", help=KEEP_RECORDING),
        pretty_results: bool = typer.Option(False, "--pretty-results", help=PRETTY_RESULTS),
        plotly_js: str = plotly_js_option(),
    ) -> None:
        """Optimise the designs of a study configuration (every key's unit is in its name;
        unknown keys are errors; relative paths are relative to the TOML). The fully
        resolved configuration is written next to the results, so any result can be
        reproduced with `cyclopt optimise out/config.resolved.toml`."""
        from ..study.config import CASE_STUDY, PRESETS, ConfigError
        from ..study.outdir import Keep
        from ._errors import study_errors
        from ._resume import settle
        from .run import execute

        def build(p: str, cfg_path: Path | None):
            return CASE_STUDY.from_preset(p, cfg_path or config)

        with study_errors(f"cyclopt optimise {config} --resume --out {out}"):
            if preset is not None and preset not in PRESETS:
                raise ConfigError(f"--preset: unknown preset {preset!r}; presets are {PRESETS}")
            settled = settle("optimise", out, resume=resume, preset=preset, config=config, dask=dask,
                             default_preset="full", build=build, load_resolved=CASE_STUDY.load)
        execute("optimise", settled, out, resume=resume, force=force, report=report, plotly_js=plotly_js,
                keep=Keep(checkpoints=keep_checkpoints, recording=keep_recording, pretty_results=pretty_results))
