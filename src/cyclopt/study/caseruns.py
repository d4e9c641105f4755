"""The case study's jobs — the baseline and every instrument × case — run one after the other or side by side.

A run has several independent jobs. With ``optimiser.workers = N > 1`` the workers
can share out either

- **whole jobs** (``optimiser.parallel = "cases"``, the default): N worker processes
  each take the next job and evaluate its designs serially. No swarm is cut into
  chunks, so no per-batch round trip to a pool and no worker waiting for the slowest
  chunk; the standard fits, verifications, miss causes and part exports run side by
  side too. Used when the run has at least two jobs and no Dask executor.
- **each swarm's evaluations** (``"evaluations"``, or a single job, or ``--dask``): the
  jobs run here, one after the other, and every optimisation spreads its swarms over
  the executor.

The results are the same either way: each job has its own seed
(:func:`cyclopt.study.build.seed_for` of its label, not of its position), its own
checkpoints, and an evaluation does not depend on where it runs (a test compares the
two modes on the quick preset). The jobs' messages reach ``echo`` as they happen,
through a queue; their stage times are merged into the run's
:class:`~cyclopt.problem.timing.StageTimer` in job order.

Ctrl-C (or SIGTERM) while jobs run side by side terminates the workers with SIGTERM,
which each running optimisation answers by writing its checkpoint
(:mod:`cyclopt.optim.interrupt`); ``--resume`` then continues every job.

Examples
--------
>>> from cyclopt.study.config import load_preset
>>> [j.label for j in case_jobs(load_preset("quick"))][:2]
['baseline', 'left/single curvature, 70 mm']
"""

from __future__ import annotations

import queue as _queue
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from ..data.taskspace import TaskSpace
from .config import StudyConfig

__all__ = ["CaseJob", "case_jobs", "run_jobs", "side_by_side"]


@dataclass(frozen=True)
class CaseJob:
    """One job of the case study: the baseline (``instrument`` and ``case`` None) or one instrument × case."""

    instrument: str | None = None
    case: str | None = None

    @property
    def label(self) -> str:
        return "baseline" if self.instrument is None else f"{self.instrument}/{self.case}"


def case_jobs(cfg: StudyConfig) -> list[CaseJob]:
    """The run's jobs in order: the baseline (if enabled), then instrument × case."""
    jobs = [CaseJob()] if cfg.baseline else []
    jobs += [CaseJob(instrument, case.name) for instrument in cfg.instruments for case in cfg.cases]
    return jobs


def side_by_side(cfg: StudyConfig, n_jobs: int, executor_spec: str | None) -> int:
    """How many worker processes run the jobs side by side (0: one after the other, here)."""
    o = cfg.optimiser
    if executor_spec or o.parallel != "cases" or o.workers < 2 or n_jobs < 2:
        return 0
    return min(o.workers, n_jobs)


def _run_job(cfg: StudyConfig, ts: TaskSpace, red: TaskSpace, job: CaseJob, *, out: Path, resume: bool, executor,
             echo, timer) -> dict[str, Any]:
    from .casestudy import run_baseline, run_case

    if job.instrument is None:
        return run_baseline(cfg, out=out, resume=resume, executor=executor, echo=echo, timer=timer)
    case = next(c for c in cfg.cases if c.name == job.case)
    return run_case(cfg, ts, red, job.instrument, case, out=out, resume=resume, executor=executor, echo=echo,
                    timer=timer)


# ---------------------------------------------------------------- in a worker
_ECHO: Any = None  # the worker's end of the message queue (set by the pool's initializer)


def _set_echo_queue(q) -> None:
    global _ECHO
    _ECHO = q


def _job_in_worker(cfg: StudyConfig, ts: TaskSpace, red: TaskSpace, job: CaseJob, out: Path,
                   resume: bool) -> tuple[dict[str, Any], dict[str, dict[str, Any]], float]:
    """Run ``job`` here, evaluating serially: ``(result, stage times, wall s)``."""
    from ..problem.timing import StageTimer, TimedExecutor

    q = _ECHO
    echo = q.put if q is not None else (lambda s: None)
    timer = StageTimer()
    t = time.perf_counter()
    result = _run_job(cfg, ts, red, job, out=out, resume=resume, executor=TimedExecutor(None), echo=echo, timer=timer)
    return result, timer.as_dict(), time.perf_counter() - t


# ---------------------------------------------------------------- the driver
def run_jobs(cfg: StudyConfig, ts: TaskSpace, red: TaskSpace, jobs: list[CaseJob], *, out: Path, resume: bool,
             executor, echo: Callable[[str], Any], timer, executor_spec: str | None = None
             ) -> tuple[list[dict[str, Any]], dict[str, float]]:
    """Run ``jobs``; their results in job order and each job's wall time (s) by label.

    ``executor`` (the run's evaluation executor) is used only when the jobs run here,
    one after the other (:func:`side_by_side` is 0).
    """
    n = side_by_side(cfg, len(jobs), executor_spec)
    results: list[dict[str, Any]] = []
    walls: dict[str, float] = {}
    if n == 0:
        for job in jobs:
            t = time.perf_counter()
            results.append(_run_job(cfg, ts, red, job, out=out, resume=resume, executor=executor, echo=echo,
                                    timer=timer))
            walls[job.label] = time.perf_counter() - t
        return results, walls
    return _run_side_by_side(cfg, ts, red, jobs, n, out=out, resume=resume, echo=echo, timer=timer)


def _drain(q, echo) -> None:
    while True:
        try:
            echo(q.get_nowait())
        except (_queue.Empty, OSError, ValueError):  # empty, or closed by a terminated worker
            return


def _run_side_by_side(cfg, ts, red, jobs, n, *, out, resume, echo, timer):
    import multiprocessing
    from concurrent.futures import FIRST_EXCEPTION, wait

    from ..optim.evaluate import ProcessPool

    echo(f"running the {len(jobs)} jobs side by side in {n} worker processes (optimiser.parallel = \"cases\")")
    q = multiprocessing.get_context("spawn").Queue()
    pool = ProcessPool(n, initializer=_set_echo_queue, initargs=(q,))
    t0 = time.perf_counter()
    try:
        # Submitted in job order: the baseline, the longest job, starts first.
        futures = [pool.submit(_job_in_worker, cfg, ts, red, job, out, resume) for job in jobs]
        pending = set(futures)
        while pending:
            done, pending = wait(pending, timeout=0.2, return_when=FIRST_EXCEPTION)
            _drain(q, echo)
            for f in done:
                f.result()  # a job's error is raised here (the others are then terminated)
    except BaseException:
        pool.terminate()  # SIGTERM: running optimisations write their checkpoints
        _drain(q, echo)
        raise
    pool.shutdown()
    _drain(q, echo)
    results, walls, evaluations = [], {}, 0
    for job, f in zip(jobs, futures):
        result, stages, wall = f.result()
        timer.merge(stages)
        evaluations += sum(int(v.get("evaluations", 0)) for v in stages.values())
        results.append(result)
        walls[job.label] = wall
    # The run's throughput: every job's evaluations over the wall time of the whole phase
    # (which also holds the fits, verifications, miss causes and exports).
    timer.record(f"all jobs, {n} side by side", {"wall_s": time.perf_counter() - t0, "evaluations": evaluations})
    return results, walls
