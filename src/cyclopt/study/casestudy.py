"""The driver of a run: the seed's baseline comparison and the ESD case study, into ``out/``.

``run_study(config, out)``:

1. the task-space: the synthetic ESD recording is generated (Motive CSV +
   ATI CSV, in a temporary folder, or kept in ``out/recording/`` with
   ``Keep(recording=True)``; ``meta.recording`` says how to regenerate it)
   and ingested through the real pipeline, then reduced for optimisation;
2. the baseline (seed §II-C): the mock-up simple task; the standard
   configuration with its L_att × L_entry grid search vs the optimised design
   under the same size limits (same scaffold, same tool length, straight
   tool), compared by dexterous workspace volume;
3. the ESD case study (seed §IV-V): per instrument × case the fitted standard
   configuration and the optimised design, with % of the task-space reached
   (every sample with its own load) and the dexterous cross-section area;
4. ``out/results.json`` (schema :mod:`cyclopt.report.schema`), every design
   as design JSON, ``report.html`` and the static figures.

Every optimisation checkpoints into ``out/checkpoints/``; a finished case is
stored there too, so ``resume=True`` skips it and continues the rest. A run
that finishes removes them after results.json and the report are written
(``Keep(checkpoints=True)`` keeps them; :func:`cyclopt.study.outdir.finish_out_dir`).

The optimiser's first swarm contains the fitted standard configuration's
vector, so the optimised design is never worse than the standard on the
objective (coverage first); the final numbers are recomputed on the full,
unreduced task-space.

The parts: the jobs (:mod:`cyclopt.study.casejobs`, run one after the other or side by side by
:mod:`cyclopt.study.caseruns`), the verification round (:mod:`cyclopt.study.verify`), the stored
best-known entries (:mod:`cyclopt.study.bestknown`), the terminal tables
(:func:`cyclopt.report.text.format_tables`).
"""

from __future__ import annotations

import importlib.util
import sys
import time
from pathlib import Path
from typing import Any, Callable

from ..data.contact import impossible_poses
from ..data.pipeline import format_impossible
from ..data.taskspace import TaskSpace
from ..optim.evaluate import ProcessPool
from ..parallel import make_executor
from ..problem.timing import StageTimer, TimedExecutor
from .. import report as reports  # its write_report / write_figures: the package's (lazy: plotly, matplotlib)
from ..report.figures import figures_dir
from ..report.schema import PaperClaim, Results, collect_meta, load_results, save_results
from .bimanual import run_bimanual
from .build import load_study_task, reduce_for_optimisation, regeneration, studied_config
from .caseruns import run_jobs
from .config import ConfigError, StudyConfig, dump_config
from .outdir import RESULTS_NAME, Keep, finish_out_dir, prepare_out_dir, read_manifest, run_lock, write_manifest
from .plan import plan_run
from .seedcompare import paper_claims

__all__ = ["run_study", "StudyInterrupted", "study_title", "task_summary_of"]


class StudyInterrupted(RuntimeError):
    """The run was interrupted (Ctrl-C); checkpoints are kept for ``--resume``."""


def study_title(cfg: StudyConfig) -> str:
    """The report's title: what was studied, on which data (never a fixed "synthetic ESD")."""
    what = "ESD case study" if cfg.name.startswith("esd") else f"case study “{cfg.name}”"
    return f"CYCLOPS {what} on the {cfg.task.label}" if cfg.task.synthetic else f"CYCLOPS {what} on {cfg.task.label}"



# ------------------------------------------------------------------------ run
def _when_done(future):
    """An iterable over ``future``'s result (a list of paths), waiting for it only when iterated."""
    yield from future.result()


def _rng_seed(job_result: dict[str, Any]) -> int:
    """A job's random seed, taken out of its result (``_seed`` in a finished case kept from before the rename)."""
    return job_result.pop("_rng_seed") if "_rng_seed" in job_result else job_result.pop("_seed")


def check_export_extra(cfg: StudyConfig) -> None:
    """Refuse ``export_parts = true`` without the 'export' extra, before anything runs."""
    missing = [m for m in ("trimesh", "manifold3d") if importlib.util.find_spec(m) is None]
    if cfg.export_parts and missing:
        raise ConfigError(f"export_parts = true needs the 'export' extra ({', '.join(missing)} not installed): "
                          "pip install 'cyclopt[export]', or set export_parts = false")


def _make_executor(cfg: StudyConfig, executor_spec: str | None):
    """The run's evaluation executor: ``--dask`` (``executor_spec``), else ``optimiser.workers`` local processes."""
    w = cfg.optimiser.workers
    return make_executor(executor_spec or (f"processes:{w}" if w > 1 else None))


def task_summary_of(ts: TaskSpace, scaffold_length: float) -> dict[str, Any]:
    """results.json's ``meta.task_summary``: samples per instrument and the impossible poses
    (:func:`cyclopt.data.contact.impossible_poses`, instruments checked back to the scaffold's
    distal plane ``x = scaffold_length``, m)."""
    return {"samples": {k: len(ts[k]) for k in ts.instruments},
            "impossible_poses": impossible_poses(ts, distal_plane_x=scaffold_length).to_dict()}


def run_study(cfg: StudyConfig, out: str | Path = "out", *, resume: bool = False, force: bool = False,
              executor_spec: str | None = None, echo: Callable[[str], Any] | None = None,
              command: str | None = None, report: bool = True, resume_hint: str | None = None,
              manifest: dict[str, Any] | None = None, keep: Keep | None = None, plotly_js: str = "inline"):
    """Run the baseline comparison and the ESD case study; write ``out/``.

    One live run per folder: ``out/.cyclopt.lock`` is held while it runs
    (:func:`cyclopt.study.outdir.run_lock`). ``manifest`` (what the command line
    ran: verb, preset, configuration file, executor) goes to ``out/run.json`` with
    ``resume_hint``, the command that continues the run, also printed on Ctrl-C.

    Parameters
    ----------
    cfg : StudyConfig
    out : path
        Output folder; refused if it holds results, unless ``resume`` or ``force``.
    resume : bool
        Continue an interrupted run from its checkpoints.
    force : bool
        Delete a previous run's results and start afresh.
    executor_spec : str, optional
        ``"local:N"`` or ``"tcp://host:port"`` (Dask), else local processes per ``cfg.optimiser.workers``.
    keep : Keep, optional
        What the finished run keeps beyond its results (default: no checkpoints, no synthetic
        recording, no pretty copy); a resumed run also keeps what the run it continues asked for.
    plotly_js : {"inline", "file"}
        The report's plotly.js: inside report.html, or plotly.min.js beside it.

    Returns
    -------
    cyclopt.report.schema.Results
    """
    command = command or " ".join(["cyclopt", *sys.argv[1:]])
    echo = echo or (lambda s: print(s, flush=True))
    # A recording read from files is loaded and checked before anything is written to ``out``
    # (no lock, no run.json, no deleted results on bad input); a synthetic one is generated
    # (into out/recording when kept), so it is checked once it is made.
    task = None
    if not cfg.task.synthetic:
        task = load_study_task(cfg, cfg.task, echo=echo)
        studied_config(cfg, {cfg.task.label: task})  # a hand the configuration requires: refused here
    with run_lock(out, command):
        return _run_study(cfg, Path(out), resume=resume, force=force, executor_spec=executor_spec, echo=echo,
                          command=command, report=report, resume_hint=resume_hint, manifest=manifest, task=task,
                          keep=keep or Keep(), plotly_js=plotly_js)


def _run_study(cfg: StudyConfig, out: Path, *, resume: bool, force: bool, executor_spec: str | None, echo,
               command: str, report: bool, resume_hint: str | None, manifest: dict[str, Any] | None,
               task: TaskSpace | None, keep: Keep, plotly_js: str = "inline"):
    check_export_extra(cfg)
    if resume:
        keep = keep.resumed(read_manifest(out))
    out = prepare_out_dir(out, resume=resume, force=force)
    hint = resume_hint or f"cyclopt run --resume --out {out}"
    recording = regeneration(cfg.task, keep.recording)
    write_manifest(out, **(manifest or {}), resume=hint, finished=False, keep=keep.as_dict(), recording=recording)
    t0 = time.perf_counter()
    dump_config(cfg, out / "config.resolved.toml")
    timings: dict[str, float] = {}
    timer = StageTimer()
    executor = TimedExecutor(_make_executor(cfg, executor_spec))
    try:
        t = time.perf_counter()
        with timer.stage("task-space preparation"):
            # A synthetic recording is regenerable from its seed (``recording``): written to out/ only when kept.
            ts = task if task is not None else load_study_task(
                cfg, cfg.task, out_dir=out / "recording" if keep.recording else None, echo=echo)
            # A hand the recording lacks is skipped (with a note): its cases, and the bimanual stage.
            cfg = studied_config(cfg, {cfg.task.label: ts}, echo)
            red = reduce_for_optimisation(ts, cfg.task.max_samples)
        counts = {k: f"{len(ts[k])} → {len(red[k])}" for k in ts.instruments}
        echo(f"task-space: samples per instrument (full → reduced for optimisation): {counts}")
        task_summary = task_summary_of(ts, cfg.design.scaffold_length_mm * 1e-3)
        echo(format_impossible(task_summary["impossible_poses"]))
        timings["task-space"] = time.perf_counter() - t
        plan = plan_run(cfg)  # the configuration translated once: the jobs see the plan only
        done, walls, bimanual_parts = run_jobs(plan, ts, red, out=out, resume=resume, executor=executor,
                                               echo=echo, timer=timer, executor_spec=executor_spec)
        timings.update(walls)
        baseline = done[0] if plan.baseline is not None else None
        cases = done[1:] if plan.baseline is not None else done
        bimanual = None
        if plan.bimanual.enabled:
            t = time.perf_counter()
            with timer.stage("bimanual"):
                bimanual = run_bimanual(plan.bimanual, ts, cases, out=out, resume=resume, executor=executor,
                                        echo=echo, computed=bimanual_parts)
            timings["bimanual"] = time.perf_counter() - t
    except KeyboardInterrupt:
        raise StudyInterrupted(f"checkpoints kept in {out / 'checkpoints'}: "
                               f"continue with `{hint}`") from None
    finally:
        executor.shutdown()
    timings["total"] = time.perf_counter() - t0
    # results.json's meta.seeds: the recording's seed, the study's optimiser seed, each job's rng_seed
    seeds = {"task": cfg.task.seed, "optimiser": cfg.optimiser.seed}
    if baseline is not None:
        seeds["baseline"] = _rng_seed(baseline)
        baseline.pop("_wall_time_s", None)
    for c in cases:
        seeds[f"{c['instrument']}/{c['case']}"] = _rng_seed(c)
        c.pop("_optimiser", None)
    meta = collect_meta(
        seeds=seeds, timings_s=timings, config=cfg.model_dump(), synthetic=cfg.task.synthetic,
        command=command,
        title=study_title(cfg), task_label=cfg.task.label,
        task_files=[Path(p).name for p in (cfg.task.path, cfg.task.motive, cfg.task.ft) if p],
        task_summary=task_summary,
        recording=recording,
        breakdown=timer.as_dict(),
        # The report states that the task-space is synthetic from ``synthetic`` itself.
    )
    results = Results(meta=meta, baseline=baseline, cases=cases, bimanual=bimanual)
    if results.cases:  # the seed paper's claims checked here, so the report only renders them
        results = results.model_copy(update={"paper_claims": [PaperClaim(**r) for r in paper_claims(results)]})
    save_results(results, out / RESULTS_NAME, pretty=keep.pretty_results)
    # What the file holds (float32 arrays as float32): the report is then the one `cyclopt report` makes.
    results = load_results(out / RESULTS_NAME)
    if report:
        with timer.stage("figures and report"):
            if cfg.optimiser.workers > 1:
                # The static figures (matplotlib) in a second process while the HTML report is built;
                # the report reads them last (its static section), so it waits only if they are not done.
                with ProcessPool(1) as pool:
                    later = pool.submit(reports.write_figures, results, figures_dir(out))
                    reports.write_report(results, out, figures=_when_done(later), plotly_js_mode=plotly_js)
            else:
                reports.write_report(results, out, figures=reports.write_figures(results, figures_dir(out)),
                                     plotly_js_mode=plotly_js)
        # The report's own time is known only once it is written: results.json gets it too.
        meta = meta.model_copy(update={"breakdown": timer.as_dict()})
        results = results.model_copy(update={"meta": meta})
        save_results(results, out / RESULTS_NAME, pretty=keep.pretty_results)
    write_manifest(out, finished=True)
    finish_out_dir(out, keep, echo)  # only now: an interrupted run keeps its checkpoints for --resume
    return results

