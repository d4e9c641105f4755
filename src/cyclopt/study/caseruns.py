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

Each worker runs numba on one thread (the workers share the cores). Before the jobs,
the workers compile the kernels between them (:mod:`cyclopt.study.warm`: in a fresh
clone each function is compiled once, not once per worker; stage ``kernels compiled or
loaded, side by side``).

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

import multiprocessing
import queue as _queue
import time
from concurrent.futures import FIRST_COMPLETED, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from ..data.taskspace import TaskSpace
from ..optim.evaluate import ProcessPool
from ..problem.timing import StageTimer, TimedExecutor
from .bimanual import compatibility_table, pair_designs, run_bimanual_case
from .casejobs import run_baseline, run_case
from .config import StudyConfig
from .warm import PHASES, warm

__all__ = ["CaseJob", "bimanual_on", "case_jobs", "run_jobs", "side_by_side"]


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
    if job.instrument is None:
        return run_baseline(cfg, out=out, resume=resume, executor=executor, echo=echo, timer=timer)
    case = next(c for c in cfg.cases if c.name == job.case)
    return run_case(cfg, ts, red, job.instrument, case, out=out, resume=resume, executor=executor, echo=echo,
                    timer=timer)


# ---------------------------------------------------------------- in a worker
_ECHO: Any = None  # the worker's end of the message queue (set by the pool's initializer)


def _init_worker(q) -> None:
    """A case worker: its messages go to the queue ``q``, and numba runs on one thread
    (the workers share the cores; public calls with ``threads=None`` then take the
    serial loops, :func:`cyclopt.workspace._numba_loops.loop_for`)."""
    global _ECHO
    _ECHO = q
    import numba

    numba.set_num_threads(1)


def _worker_echo() -> Callable[[str], Any]:
    """This worker's ``echo``: into the parent's message queue (or nowhere, outside a run's pool)."""
    q = _ECHO
    return q.put if q is not None else (lambda s: None)


def _job_in_worker(cfg: StudyConfig, ts: TaskSpace, red: TaskSpace, job: CaseJob, out: Path,
                   resume: bool) -> tuple[dict[str, Any], dict[str, dict[str, Any]], float, dict[str, Any]]:
    """Run ``job`` here, evaluating serially: ``(result, stage times, wall s, stage spans)``."""
    echo = _worker_echo()
    timer = StageTimer()
    t = time.perf_counter()
    result = _run_job(cfg, ts, red, job, out=out, resume=resume, executor=TimedExecutor(None), echo=echo, timer=timer)
    return result, timer.as_dict(), time.perf_counter() - t, timer.spans()


# ---------------------------------------------------------------- the driver
def run_jobs(cfg: StudyConfig, ts: TaskSpace, red: TaskSpace, jobs: list[CaseJob], *, out: Path, resume: bool,
             executor, echo: Callable[[str], Any], timer, executor_spec: str | None = None
             ) -> tuple[list[dict[str, Any]], dict[str, float], dict[str, Any] | None]:
    """Run ``jobs``: their results in job order, each job's wall time (s) by label, and the
    bimanual parts computed side by side (None when the jobs ran here).

    ``executor`` (the run's evaluation executor) is used only when the jobs run here,
    one after the other (:func:`side_by_side` is 0). Side by side, the bimanual joint
    optimisations and compatibility table run in the workers too (for
    ``run_bimanual(computed=...)``).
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
        return results, walls, None
    return _run_side_by_side(cfg, ts, red, jobs, n, out=out, resume=resume, echo=echo, timer=timer)


def _drain(q, echo) -> None:
    while True:
        try:
            echo(q.get_nowait())
        except (_queue.Empty, OSError, ValueError):  # empty, or closed by a terminated worker
            return


def bimanual_on(cfg: StudyConfig) -> bool:
    """Whether a run has a bimanual stage: enabled, and both hands studied."""
    return cfg.bimanual.enabled and all(h in cfg.instruments for h in ("left", "right"))


def _joint_cases(cfg: StudyConfig) -> list[str]:
    """The joint cases the bimanual stage optimises (those of ``bimanual.joint_cases`` the run has)."""
    names = {c.name for c in cfg.cases}
    return [n for n in cfg.bimanual.joint_cases if n in names] if bimanual_on(cfg) else []


def _joint_in_worker(cfg: StudyConfig, ts: TaskSpace, name: str, per_hand: dict[str, dict[str, Any]], out: Path,
                     resume: bool) -> tuple[dict[str, Any], dict[str, dict[str, Any]], float, dict[str, Any]]:
    """One joint bimanual case (:func:`cyclopt.study.bimanual.run_bimanual_case`), evaluated serially."""
    echo = _worker_echo()
    t = time.perf_counter()
    case = next(c for c in cfg.cases if c.name == name)
    sep, std = pair_designs(name, per_hand)
    b = cfg.bimanual
    result = run_bimanual_case(cfg, ts, case, separate=sep, standard=std, options=b.options(), max_evals=b.max_evals,
                               out=out, resume=resume, executor=None, echo=echo)
    wall = time.perf_counter() - t
    return result, {f"bimanual/{name} (joint)": {"wall_s": wall}}, wall, {}


def _compatibility_in_worker(cfg: StudyConfig, ts: TaskSpace, cases: list[dict[str, Any]]
                             ) -> tuple[list[dict[str, Any]], dict[str, dict[str, Any]], float, dict[str, Any]]:
    """The bimanual compatibility table of the finished cases (:func:`cyclopt.study.bimanual.compatibility_table`)."""
    t = time.perf_counter()
    table = compatibility_table(cfg, ts, cases, options=cfg.bimanual.options())
    wall = time.perf_counter() - t
    return table, {"bimanual/compatibility": {"wall_s": wall}}, wall, {}


def _warm_workers(pool, timer) -> None:
    """Compile the kernels once between the workers (:mod:`cyclopt.study.warm`): each phase's
    groups at the same time, one per worker, then the next phase, which loads what the first
    compiled from numba's cache. A fresh clone compiles each function once instead of once per
    worker; with a warm cache this only loads them (what the jobs would do anyway)."""
    t = time.perf_counter()
    for phase in PHASES:
        futures = [pool.submit(warm, group) for group in phase]
        wait(futures)
        for f in futures:
            f.result()
    timer.record("kernels compiled or loaded, side by side", {"wall_s": time.perf_counter() - t})


def _run_side_by_side(cfg, ts, red, jobs, n, *, out, resume, echo, timer):
    """The jobs in ``n`` workers; as soon as both hands of a joint bimanual case are done its joint
    optimisation becomes a job too, and the compatibility table one when every case is done.
    Returns ``(results, walls, bimanual parts for run_bimanual(computed=...))``."""
    echo(f"running the {len(jobs)} jobs side by side in {n} worker processes (optimiser.parallel = \"cases\")")
    q = multiprocessing.get_context("spawn").Queue()
    pool = ProcessPool(n, initializer=_init_worker, initargs=(q,))
    t0 = time.perf_counter()
    _warm_workers(pool, timer)
    tasks: dict[Any, tuple[str, str]] = {}
    finished: dict[tuple[str, str], tuple[Any, dict[str, dict[str, Any]], float, dict[str, Any]]] = {}
    # At most n tasks in flight, so that a task that becomes ready later (a joint bimanual case, the
    # compatibility table) goes before the case jobs still waiting: it is last to become ready, and the
    # run ends with it otherwise. The case jobs go in job order: the baseline, the longest, first.
    ready: list[tuple[tuple[str, str], Callable, tuple]] = [
        (("job", job.label), _job_in_worker, (cfg, ts, red, job, out, resume)) for job in jobs]
    joint_left = _joint_cases(cfg)
    compat_wanted = bimanual_on(cfg)
    try:
        while ready or len(finished) < len(tasks):
            while ready and len(tasks) - len(finished) < n:
                key, fn, args = ready.pop(0)
                tasks[pool.submit(fn, *args)] = key
            running = [f for f, key in tasks.items() if key not in finished]
            done, _ = wait(running, timeout=0.2, return_when=FIRST_COMPLETED)
            _drain(q, echo)
            for f in done:
                finished[tasks[f]] = f.result()  # a job's error is raised here (the others are then terminated)
            results = {label: finished[("job", label)][0] for kind, label in finished if kind == "job"}
            for name in list(joint_left):
                hands = {h: results.get(f"{h}/{name}") for h in ("left", "right")}
                if all(v is not None for v in hands.values()):
                    ready.insert(0, (("joint", name), _joint_in_worker, (cfg, ts, name, hands, out, resume)))
                    joint_left.remove(name)
            if compat_wanted and len(results) == len(jobs):
                cases = [results[j.label] for j in jobs if j.instrument is not None]
                ready.insert(0, (("compatibility", ""), _compatibility_in_worker, (cfg, ts, cases)))
                compat_wanted = False
    except BaseException:
        pool.terminate()  # SIGTERM: running optimisations write their checkpoints
        _drain(q, echo)
        raise
    pool.shutdown()
    _drain(q, echo)
    out_results, walls, evaluations, optimised = [], {}, 0, 0
    for job in jobs:
        result, stages, wall, spans = finished[("job", job.label)]
        timer.merge(stages, spans)
        evaluations += sum(int(v.get("evaluations", 0)) for v in stages.values())
        optimised += sum(int(v.get("evaluations", 0)) for k, v in stages.items() if k.endswith("/optimisation"))
        out_results.append(result)
        walls[job.label] = wall
    parts: dict[str, Any] = {"joint": {}}
    for (kind, key), (value, stages, _, spans) in finished.items():
        if kind == "joint":
            parts["joint"][key] = value
        elif kind == "compatibility":
            parts["compatibility"] = value
        if kind != "job":
            timer.merge(stages, spans)
    # The run's throughput: every job's evaluations over the wall time of the whole phase
    # (which also holds the fits, verifications, miss causes, exports and the bimanual parts) ...
    timer.record(f"all jobs, {n} side by side", {"wall_s": time.perf_counter() - t0, "evaluations": evaluations})
    # ... and over the wall time during which some job was optimising (the union of the jobs'
    # optimisation spans, workers side by side): the wall time per evaluation with n workers.
    timer.record(f"optimisations, {n} side by side", {"wall_s": timer.busy_s("/optimisation"),
                                                      "evaluations": optimised})
    return out_results, walls, parts
